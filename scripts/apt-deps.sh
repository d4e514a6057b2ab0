# Installs the Debian packages the tests need (firmware toolchain, simavr, chromium) when run
# as root and they are missing. Without root it only reports what is missing; the tests then
# fail under CI=true and skip otherwise.
set -uo pipefail
# gcc, libc6-dev: build the simavr harness of tests/support/emulator.py (the kinematics are
# pure Python and need no compiler)
# mosquitto: the real broker of the lab tests (tests/lab) and benchmarks/lab.py.
PKGS=(gcc-avr avr-libc binutils-avr arduino-core-avr libsimavr-dev libsimavr2 simavr
      doctest-dev gcc libc6-dev g++ make chromium avrdude openssl
      mosquitto)
missing=()
for p in "${PKGS[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
    echo "installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y --no-install-recommends "${missing[@]}" >/tmp/armpendant-apt.log 2>&1 || {
        apt-get update >/dev/null 2>&1 &&
        apt-get install -y --no-install-recommends "${missing[@]}" >/tmp/armpendant-apt.log 2>&1
    } || { echo "apt-get failed, see /tmp/armpendant-apt.log"; tail -5 /tmp/armpendant-apt.log; }
else
    echo "not root: please install ${missing[*]} (sudo apt-get install ...)"
fi
