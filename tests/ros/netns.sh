# Sourced by the DDS tests (interop.sh, estimate.sh): re-run the calling script inside a
# private network namespace (unshare --net, needs root) whose only interface is loopback,
# with multicast routed to it, so nothing can reach any other address (interop-notes B.1);
# Cyclone DDS told to use lo. $netns_name names the caller in messages.
if [[ "${TWIN_IN_NETNS:-}" != 1 ]]; then
  command -v unshare >/dev/null || { echo "$netns_name: needs unshare (util-linux)" >&2; exit 1; }
  exec unshare --net env TWIN_IN_NETNS=1 bash "$0" "$@"
fi
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
# the namespace must hold nothing but loopback
others=$(ip -o link show | awk -F': ' '$2 != "lo" {print $2}')
if [[ -n "$others" ]]; then echo "$netns_name: unexpected interfaces in the namespace: $others" >&2; exit 1; fi
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces></General></Domain></CycloneDDS>'
export ROS_DISTRO=jazzy
