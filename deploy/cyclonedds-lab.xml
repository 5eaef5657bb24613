<?xml version="1.0" encoding="UTF-8" ?>
<!-- Cyclone DDS profile for a lab network: ecavd on the valve host, ecavctl / ecavmon / lab scripts on other
     hosts of the same subnet. Point every program at it (deploy/README.md):

         export ECAV_IFACE=eth1          # the lab NIC of THIS host (ip -br addr); default eth0
         export CYCLONEDDS_URI=file:///usr/share/ecav/cyclonedds-lab.xml

     Cyclone expands ${VAR}, ${VAR:-default} in this file from each process's environment, so one file serves
     every host. Nothing here is host specific except what the variables select:
         ECAV_IFACE      network interface DDS uses (name as in `ip link`), default eth0
         ECAV_DOMAIN     default DDS domain id of programs given none (domain option, [service] domain), default 0
         ECAV_MULTICAST  true (default): SPDP discovery and data by multicast 239.255.0.1;
                         false: unicast only, list the other hosts under Discovery/Peers below
         ECAV_MAX_PARTICIPANTS  highest automatic participant index (default 60), see below -->
<CycloneDDS xmlns="https://cdds.io/config">
  <!-- The first Domain element with a number sets the domain of programs started without one
       (DDS_DOMAIN_DEFAULT). It carries no settings on purpose: the settings below are under Id="any" so that a
       program started with another domain (ecavd given domain 12) still gets them. A profile whose only Domain
       element has a number leaves every other domain on Cyclone's defaults: all interfaces, multicast. -->
  <Domain Id="${ECAV_DOMAIN:-0}" />
  <Domain Id="any">
    <General>
      <Interfaces>
        <!-- Exactly one interface, by name: DDS never wanders onto another NIC (Wi-Fi, the campus network, a
             docker bridge). presence_required: the program fails at start if the interface is missing. -->
        <NetworkInterface name="${ECAV_IFACE:-eth0}" presence_required="true" />
      </Interfaces>
      <!-- Multicast: true is plain multicast discovery and data (SPDP to 239.255.0.1, the default group).
           Turn it off (ECAV_MULTICAST=false) on networks whose switches drop or flood multicast, or on Wi-Fi;
           then discovery needs the Peers list below. "spdp" would keep multicast for discovery only. -->
      <AllowMulticast>${ECAV_MULTICAST:-true}</AllowMulticast>
      <!-- Telemetry at 5 kHz in batches of 10 is about 500 samples/s of ~1.4 kB each; the default 14720 B
           messages suit a switched wired LAN. -->
    </General>
    <Discovery>
      <!-- Automatic participant index: each process on a host takes the next free index and with it its own
           unicast port pair; peers are probed on indices 0..MaxAutoParticipantIndex. A lab host runs ecavd,
           a few ecavctl (one participant per call, short-lived), ecavmon and scripts: 60 leaves room for all
           of them and keeps unicast discovery to 61 ports per peer. -->
      <ParticipantIndex>auto</ParticipantIndex>
      <!-- A participant whose first discovery packets are lost is found at the next periodic SPDP message:
           Cyclone's default SPDPInterval is 30 s. On a lossy link (Wi-Fi) shorten it, at the cost of one
           small multicast per participant per interval:
      <SPDPInterval>2s</SPDPInterval>
      -->
      <MaxAutoParticipantIndex>${ECAV_MAX_PARTICIPANTS:-60}</MaxAutoParticipantIndex>
      <!-- Unicast peers: with ECAV_MULTICAST=false Cyclone only finds the hosts listed here (list every other
           host, or at least the valve host on each client and every client on the valve host). Harmless with
           multicast on: peers are then pinged in addition. Examples (replace with your hosts):
      <Peers>
        <Peer address="10.77.0.1" />   valve host running ecavd
        <Peer address="10.77.0.2" />   operator workstation
        <Peer address="lab-pc-3.local" />
      </Peers>
      -->
    </Discovery>
    <Internal>
      <Watermarks>
        <!-- Writer history cache high-water mark: lets a telemetry burst (or a slow reader's retransmits) be
             buffered rather than blocking the service's DDS thread beyond the writer's 5 ms max blocking. -->
        <WhcHigh>2MB</WhcHigh>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
