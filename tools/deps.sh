#!/bin/sh
# deps.sh [build|test|python|cortexm|targets] — install the Debian packages a target needs, if missing.
# Only installs what is absent; needs root (or sudo) for apt-get.
set -e
want=""
need() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed" || want="$want $1"; }
case "${1:-build}" in
  build|test) need libopenblas-dev; need libcmocka-dev; need pkg-config ;;
  python)     need python3-torch; need python3-numpy; need python3-scipy; need python3-regex ;;
  cortexm)    need gcc-arm-none-eabi; need libnewlib-arm-none-eabi; need qemu-system-arm ;;
  # every row of cortexm/targets.tsv: the Arm rows and RV32IMAC (picolibc, qemu-system-riscv32)
  targets)    need gcc-arm-none-eabi; need libnewlib-arm-none-eabi; need qemu-system-arm
              need gcc-riscv64-unknown-elf; need picolibc-riscv64-unknown-elf; need qemu-system-misc ;;
  fuzz)       need clang; need libclang-rt-14-dev ;;
esac
[ -z "$want" ] && exit 0
echo "installing:$want" >&2
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq >&2 || true
$SUDO apt-get install -y -qq $want >&2
