#!/usr/bin/env bash
# Build the firmware example for the Cortex-M7 and run it on QEMU's Arm MPS2-AN500; run the
# same loop on the host from the same plan image; check that the two landings agree to
# 1e-9 degrees (and report whether their bits agree); report the firmware's flash, static RAM
# and stack.
#
# Needs: rustup target thumbv7em-none-eabihf, qemu-system-arm, binutils-arm-none-eabi
# (`.ci/run` installs them). Exit status 0 when everything holds, 1 otherwise.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
out="$root/target/firmware"
mkdir -p "$out"
plan="$out/plan.bin"
elf="$here/target/thumbv7em-none-eabihf/release/flatfall-firmware"

echo "==> export the plan (Table I reversed, paper laptop) on the host"
(cd "$root" && cargo run --locked --release --quiet --example fly_plan -- export "$plan")

echo "==> build the firmware (thumbv7em-none-eabihf, release)"
# The ELF is read from firmware/target whatever CARGO_TARGET_DIR says.
(cd "$here" && FLATFALL_PLAN="$plan" cargo build --locked --release --target thumbv7em-none-eabihf \
    --target-dir "$here/target")

echo "==> run it on QEMU (mps2-an500, Cortex-M7)"
fw_out="$out/qemu.txt"
timeout 30 qemu-system-arm -machine mps2-an500 -cpu cortex-m7 -nographic -monitor none \
    -serial none -semihosting-config enable=on,target=native -kernel "$elf" >"$fw_out" || {
    status=$?
    cat "$fw_out"
    echo "QEMU failed (status $status; 124 = the 30 s timeout)" >&2
    exit 1
}
fw_line=$(grep '^firmware: final_error_deg ' "$fw_out")
fw_bits=$(grep '^firmware: final_error_bits ' "$fw_out" | cut -d' ' -f3-)
stack=$(grep '^firmware: stack_bytes ' "$fw_out" | awk '{print $3, $4}')

echo "==> the same loop on the host"
host_out=$(cd "$root" && cargo run --locked --release --quiet --example fly_plan -- fly "$plan")
host_line=$(grep '^host: final_error_deg ' <<<"$host_out")
host_bits=$(grep '^host: final_error_bits ' <<<"$host_out" | cut -d' ' -f3-)

echo "$fw_line"
echo "$host_line"
if [ "$fw_bits" = "$host_bits" ]; then
    echo "the four landing errors are the same f64s on both ($fw_bits)"
else
    echo "the landing errors' bits differ: firmware $fw_bits, host $host_bits"
fi

echo "==> sizes (arm-none-eabi-size)"
read -r text data bss < <(arm-none-eabi-size "$elf" | awk 'NR == 2 {print $1, $2, $3}')
read -r stack_total stack_loop <<<"$stack"
flash=$((text + data))
ram=$((data + bss))
echo "flash (text + rodata + data image) $flash bytes ($(awk "BEGIN {printf \"%.1f\", $flash / 1024}") KiB)"
echo "static RAM (data + bss)            $ram bytes"
echo "stack high-water mark              $stack_total bytes ($stack_loop in the control loop)"
echo "RAM with the stack                 $((ram + stack_total)) bytes ($(awk "BEGIN {printf \"%.1f\", ($ram + $stack_total) / 1024}") KiB)"

echo "==> agreement"
python3 - "$fw_line" "$host_line" "$flash" "$((ram + stack_total))" <<'PY'
import sys

fw, host = (line.split()[2:] for line in sys.argv[1:3])
flash, ram = int(sys.argv[3]), int(sys.argv[4])
worst = max(abs(float(a) - float(b)) for a, b in zip(fw, host))
print(f"largest difference {worst:.3e} deg")
ok = len(fw) == len(host) == 4 and worst <= 1e-9
if flash > 48 * 1024:
    print(f"over budget: flash {flash} bytes > 48 KiB")
    ok = False
if ram > 8 * 1024:
    print(f"over budget: RAM with the stack {ram} bytes > 8 KiB")
    ok = False
sys.exit(0 if ok else 1)
PY
