# Sourced by the deploy shell tests. free_port_block N prints the first of N consecutive ports that
# are free on 0.0.0.0, picked at random below the kernel's ephemeral range: outgoing connections
# (ssh clients, other tests running in parallel) take ports in that range at any time, so a block
# found free there can be taken before the learner binds it. Bounded: 1000 tries.
free_port_block() {
  python3 - "$1" <<'PY'
import random, socket, sys
n = int(sys.argv[1])
try:
    lo, hi = map(int, open("/proc/sys/net/ipv4/ip_local_port_range").read().split())
except OSError:
    lo, hi = 32768, 60999
first, last = 10000, lo - n
if last - first < 1000:  # an unusual ephemeral range: pick above it
    first, last = hi + 1, 65535 - n
def free(p):
    s = socket.socket()
    try:
        s.bind(("0.0.0.0", p))
        return True
    except OSError:
        return False
    finally:
        s.close()
for _ in range(1000):
    base = random.randint(first, last)
    if all(free(base + k) for k in range(n)):
        print(base)
        sys.exit(0)
sys.exit("free_port_block: no %d consecutive free ports in [%d, %d]" % (n, first, last + n))
PY
}
