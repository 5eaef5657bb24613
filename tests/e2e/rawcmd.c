/* rawcmd: test tool that publishes one ecav Command with any field values, including ones ecavctl refuses to
 * send (NaN, inf, unknown kinds, empty client ids), and prints the ack as "CODE REASON".
 * Usage: rawcmd DOMAIN VALVE_ID CLIENT_ID SEQ KIND POSITION_MM VALID_FOR_MS
 * Exit 0 when an ack arrived (whatever its code), 3 when none did within 5 s, 4 when the local DDS writer
 * refused the sample. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ecav/topics.h"

int main(int argc, char **argv)
{
    if (argc != 8) {
        fprintf(stderr, "usage: rawcmd DOMAIN VALVE_ID CLIENT_ID SEQ KIND POSITION_MM VALID_FOR_MS\n");
        return 2;
    }
    dds_entity_t pp = dds_create_participant((dds_domainid_t)atoi(argv[1]), NULL, NULL);
    if (pp < 0) {
        fprintf(stderr, "rawcmd: participant: %s\n", dds_strretcode(pp));
        return 1;
    }
    dds_entity_t tc = ecav_topic_create(pp, ECAV_T_COMMAND), ta = ecav_topic_create(pp, ECAV_T_COMMAND_ACK);
    dds_qos_t *q = ecav_qos(ECAV_T_COMMAND);
    dds_entity_t wr = dds_create_writer(pp, tc, q, NULL);
    dds_delete_qos(q);
    q = ecav_qos(ECAV_T_COMMAND_ACK);
    dds_entity_t rd = dds_create_reader(pp, ta, q, NULL);
    dds_delete_qos(q);

    /* Wait for the service's reader and for our ack reader to match its writer. */
    dds_publication_matched_status_t pm = {0};
    dds_subscription_matched_status_t sm = {0};
    for (int i = 0; i < 500 && (pm.current_count == 0 || sm.current_count == 0); i++) {
        dds_get_publication_matched_status(wr, &pm);
        dds_get_subscription_matched_status(rd, &sm);
        dds_sleepfor(DDS_MSECS(10));
    }
    if (pm.current_count == 0 || sm.current_count == 0) {
        fprintf(stderr, "rawcmd: no service\n");
        dds_delete(pp);
        return 3;
    }
    ecav_Command c;
    memset(&c, 0, sizeof(c));
    snprintf(c.valve_id, sizeof(c.valve_id), "%s", argv[2]);
    snprintf(c.client_id, sizeof(c.client_id), "%s", argv[3]);
    c.seq = (uint32_t)strtoul(argv[4], NULL, 10);
    c.kind = (ecav_CommandKind)atoi(argv[5]);
    c.position_mm = strtod(argv[6], NULL);
    c.valid_for_ms = (uint32_t)strtoul(argv[7], NULL, 10);
    dds_return_t wrc = dds_write(wr, &c);
    if (wrc < 0) {
        /* Cyclone's serializer refuses some values itself (an enum outside CommandKind, for one). */
        printf("write-refused %s\n", dds_strretcode(wrc));
        dds_delete(pp);
        return 4;
    }

    /* No ack after 1 s: write the same command again (same seq). The service applies a seq once and answers
     * a repeat with the ack it gave, so this only covers a sample lost to a discovery race. */
    for (int i = 0; i < 500; i++) {
        if (i > 0 && i % 100 == 0)
            (void)dds_write(wr, &c);
        ecav_CommandAck ack;
        void *p = &ack;
        dds_sample_info_t info;
        while (dds_take(rd, &p, &info, 1, 1) == 1) {
            if (info.valid_data && strcmp(ack.client_id, c.client_id) == 0 && ack.seq == c.seq) {
                printf("%d %s\n", ack.code, ack.reason);
                dds_delete(pp);
                return 0;
            }
        }
        dds_sleepfor(DDS_MSECS(10));
    }
    fprintf(stderr, "rawcmd: no ack\n");
    dds_delete(pp);
    return 3;
}
