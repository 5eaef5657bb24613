<?xml version="1.0" encoding="UTF-8" ?>
<!-- Cyclone DDS profile for one machine: every participant on the loopback interface, unicast discovery to
     127.0.0.1 (lo has no multicast), automatic participant index. Used by CI, the tests and the README's
     quick start, so nothing leaves the host:  export CYCLONEDDS_URI=file://$PWD/deploy/cyclonedds-loopback.xml -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo" />
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1" />
      </Peers>
    </Discovery>
    <Internal>
      <Watermarks>
        <WhcHigh>2MB</WhcHigh>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
