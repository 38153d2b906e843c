#!/usr/bin/env bash
# Runs canalid's identification benchmarks and the Python peers in the same session, for
# BENCHMARKS.md. Usage: bash bench/peers/run_all.sh   (from the repository root)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
cd "$root"
bash "$here/setup.sh" >/dev/null
py="$here/.venv/bin/python"
echo "== canalid (divan) =="
cargo bench -p canalid-ident --bench ident 2>/dev/null | sed -n '/^ident/,$p'
echo "== pysib 0.2.5 on the 420-sample ARMAX case =="
data=$(mktemp -d)/armax_seed1.csv
"$py" "$here/gen_armax.py" "$data" --seed 1 >/dev/null
for s in armax oe arx; do
  "$py" "$here/pem_peer.py" "$data" --input u --output y --na 2 --nb 2 --nc 2 --nk 6 \
    --structure "$s" --repeat 5 | "$py" -c 'import json,sys; d=json.load(sys.stdin); print(d["structure"], "median %.3f ms, min %.3f ms, V = %.10e" % (d["timing_ms"]["median"], d["timing_ms"]["min"], d["cost"]["V"]))'
done
echo "== numpy / scipy on 10^6 samples =="
"$py" "$here/arx_numpy.py" --repeat 10
echo "== canalid loops (divan) =="
cargo bench -p canalid-design --bench loops 2>/dev/null | sed -n '/^loops/,$p'
echo "== python-control 0.10.2, Pade-5 delay, paper 001 integer design =="
"$py" "$here/loop_control.py" --repeat 20 --sweep 500
echo "== python-control 0.10.2, Pade-5 delays, paper 001 pump loop (Table 1) =="
"$py" "$here/pump_loop_control.py" --repeat 10
