#!/usr/bin/env bash
# Build flatfall's static library with the C interface, compile examples/c/fly.c against
# include/flatfall.h with the system C compiler, fly a plan image with it and with the host
# example (`fly_plan fly`), and check that the two landings agree to 1e-9 degrees (and say
# whether their bits agree). PLAN defaults to a fresh export of Table I reversed.
# Exit status 0 when they agree, 1 otherwise.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
out=target/c-example
mkdir -p "$out"
plan=${PLAN:-$out/plan.bin}
CC=${CC:-cc}

if [ -z "${PLAN:-}" ]; then
    cargo run --locked --release --quiet --example fly_plan -- export "$plan"
fi
echo "==> the header's constants are the library's"
python3 - <<'PY'
import re
import sys

header = open("include/flatfall.h").read()
rust = open("src/capi.rs").read()
defines = dict(re.findall(r"#define (FF_[A-Z_]+) \(?(-?\d+)\)?", header))
consts = dict(re.findall(r"pub const (FF_[A-Z_]+): \w+ = (-?\d+);", rust))
missing = {k: v for k, v in consts.items() if defines.get(k) != v}
print(f"{len(consts)} constants compared")
sys.exit(f"header and src/capi.rs disagree: {missing}" if missing or not consts else 0)
PY
echo "==> static library: cargo rustc --release --lib --features capi --crate-type staticlib"
# Built into ./target whatever CARGO_TARGET_DIR says: the compile below links it from there.
libs=$(cargo rustc --locked --release --lib --features capi --crate-type staticlib \
    --target-dir "$root/target" -- --print native-static-libs 2>&1 | tee "$out/build.log" |
    sed -n 's/.*native-static-libs: //p' | tail -n 1)
echo "==> $CC examples/c/fly.c target/release/libflatfall.a $libs"
# shellcheck disable=SC2086 # the library list is words
"$CC" -std=c11 -O2 -Wall -Wextra -Werror -ffp-contract=off -Iinclude examples/c/fly.c \
    target/release/libflatfall.a $libs -o "$out/fly"

c_out=$("$out/fly" "$plan")
host_out=$(cargo run --locked --release --quiet --example fly_plan -- fly "$plan")
c_line=$(grep '^c: final_error_deg ' <<<"$c_out")
host_line=$(grep '^host: final_error_deg ' <<<"$host_out")
c_bits=$(grep '^c: final_error_bits ' <<<"$c_out" | cut -d' ' -f3-)
host_bits=$(grep '^host: final_error_bits ' <<<"$host_out" | cut -d' ' -f3-)
echo "$c_line"
echo "$host_line"
if [ "$c_bits" = "$host_bits" ]; then
    echo "the four landing errors are the same f64s in C and Rust ($c_bits)"
else
    echo "the landing errors' bits differ: C $c_bits, Rust $host_bits"
fi
python3 - "$c_line" "$host_line" <<'PY'
import sys

c, host = (line.split()[2:] for line in sys.argv[1:3])
worst = max(abs(float(a) - float(b)) for a, b in zip(c, host))
print(f"largest difference {worst:.3e} deg")
sys.exit(0 if len(c) == len(host) == 4 and worst <= 1e-9 else 1)
PY
