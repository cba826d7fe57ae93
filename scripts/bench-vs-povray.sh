#!/usr/bin/env bash
# Times raycsg against POV-Ray 3.7 on the benchmark scene bench1, in one run:
# 640×480, 1 sample per pixel, no antialiasing, at 1 and at 2 threads.
#
#   scripts/bench-vs-povray.sh          (run from the repository root)
#
# `raycsg bench compare` does the same for every benchmark scene (bench1,
# sphere unions of 10 to 100 000 spheres, glass-and-mirror) without
# hyperfine, and adds the mesh approach (manifold3d + Embree); this script
# stays as the hyperfine-based cross-check of its bench1 numbers.
#
# Two numbers are reported for each renderer, because a POV-Ray process
# carries about 0.7 s of start-up that has nothing to do with tracing:
#   - whole process: wall time of the command, measured by hyperfine;
#   - trace: the renderer's own trace time, taken from separate runs
#     (raycsg: `stages.trace` of its `--stats --json` output; POV-Ray: the
#     "Trace Time" line of the statistics it prints on stderr).
# Each is the median over the runs. The two renderers are measured in
# alternation, round by round, so that both see the same machine load.
#
# Environment:
#   ROUNDS       rounds per thread count (default 5); each round times each
#                renderer once after one warm-up run, then collects one trace
#                time from each. The order of the two flips every round.
#   THREADS      thread counts to measure (default "1 2")
#   POV_SCENE    the POV-Ray scene (default csg-scenes/bench1.pov if present,
#                else /work/shared/bench/bench1.pov)
#   RAYCSG_SCENE the raycsg scene (default csg-scenes/bench1.ron)
#   KEEP_DIR     if set, the hyperfine exports, logs and images are copied here
#   RAYCSG       a raycsg binary to use instead of building target/release/raycsg
#
# Needs: cargo, python3, povray and hyperfine
# (apt-get update && apt-get install -y povray hyperfine).
set -euo pipefail

readonly WIDTH=640
readonly HEIGHT=480
readonly ROUNDS="${ROUNDS:-5}"
readonly THREADS="${THREADS:-1 2}"
readonly RAYCSG_SCENE="${RAYCSG_SCENE:-csg-scenes/bench1.ron}"
if [[ -z "${POV_SCENE:-}" ]]; then
    if [[ -f csg-scenes/bench1.pov ]]; then
        POV_SCENE=csg-scenes/bench1.pov
    else
        POV_SCENE=/work/shared/bench/bench1.pov
    fi
fi
readonly POV_SCENE

die() {
    echo "bench-vs-povray: $*" >&2
    exit 1
}

# --- preconditions --------------------------------------------------------

[[ -f Cargo.toml && -d csg-scenes ]] || die "run this from the repository root"
for tool in povray hyperfine; do
    command -v "$tool" >/dev/null \
        || die "'$tool' not found; install it with: apt-get update && apt-get install -y povray hyperfine"
done
command -v python3 >/dev/null || die "'python3' not found (it parses the JSON results)"
command -v cargo >/dev/null || die "'cargo' not found"
[[ -f "$RAYCSG_SCENE" ]] || die "raycsg scene '$RAYCSG_SCENE' not found"
[[ -f "$POV_SCENE" ]] || die "POV-Ray scene '$POV_SCENE' not found (set POV_SCENE)"
[[ "$ROUNDS" =~ ^[1-9][0-9]*$ ]] || die "ROUNDS must be a positive integer, found '$ROUNDS'"

if [[ -z "${RAYCSG:-}" ]]; then
    echo "building raycsg (release)..." >&2
    cargo build --release --quiet
    RAYCSG=target/release/raycsg
fi
readonly RAYCSG
[[ -x "$RAYCSG" ]] || die "raycsg binary '$RAYCSG' not found or not executable"
"$RAYCSG" render --help >/dev/null 2>&1 \
    || die "'$RAYCSG render' does not run: this raycsg has no render command"

tmp="$(mktemp -d)"
cleanup() {
    if [[ -n "${KEEP_DIR:-}" ]]; then
        mkdir -p "$KEEP_DIR" && cp -r "$tmp"/. "$KEEP_DIR"/
    fi
    rm -rf "$tmp"
}
trap cleanup EXIT
# POV-Ray renders a private copy, so that nothing it writes lands in the repo.
cp "$POV_SCENE" "$tmp/bench1.pov"

# --- the two commands -----------------------------------------------------

# The command lines for thread count $1; no shell quoting is needed (the paths
# come from mktemp and the repo), so hyperfine runs them without a shell (-N).
raycsg_cmd() {
    echo "$RAYCSG render $RAYCSG_SCENE -o $tmp/raycsg.png --width $WIDTH --height $HEIGHT" \
        "--spp 1 --threads $1 --stats --json"
}
pov_cmd() {
    echo "povray +I$tmp/bench1.pov +W$WIDTH +H$HEIGHT -D -A +WT$1 +O$tmp/pov.png"
}

# Trace seconds of one raycsg run: `stages.trace` of the JSON on stdout.
raycsg_trace() {
    local out
    out="$($(raycsg_cmd "$1") 2>"$tmp/stderr.txt")" \
        || die "raycsg failed: $(raycsg_cmd "$1")"$'\n'"$(tail -n 20 "$tmp/stderr.txt")"
    printf '%s\n' "$out" >>"$tmp/raycsg-$1.log"
    python3 -c '
import json, sys
text = sys.argv[1].strip()
try:
    d = json.loads(text)
except ValueError:  # other lines around the object: take the last one that is JSON
    d = json.loads([l for l in text.splitlines() if l.startswith("{")][-1])
cam = d.get("rays", {}).get("camera")
if cam is not None and cam != int(sys.argv[2]):
    print(f"bench-vs-povray: warning: raycsg traced {cam} camera rays, expected {sys.argv[2]}",
          file=sys.stderr)
print(d["stages"]["trace"])
' "$out" "$((WIDTH * HEIGHT))" || die "could not read stages.trace from raycsg's output: $out"
}

# Trace seconds of one POV-Ray run, from the stderr line
#   "  Trace Time:       0 hours  0 minutes  0 seconds (0.172 seconds)".
pov_trace() {
    local err
    err="$($(pov_cmd "$1") 2>&1 >/dev/null)" \
        || die "povray failed: $(pov_cmd "$1")"$'\n'"$(tail -n 20 <<<"$err")"
    printf '%s\n' "$err" >>"$tmp/pov-$1.log"
    python3 -c '
import re, sys
m = re.search(r"^\s*Trace Time:.*\(\s*([0-9.]+) seconds\)", sys.argv[1], re.M)
if not m:
    sys.exit("bench-vs-povray: no \"Trace Time: ... (S seconds)\" line in POV-Ray output")
print(m.group(1))
' "$err"
}

# --- measuring ------------------------------------------------------------

# One run of each first, so that a failure is reported with its own message
# (hyperfine would only give the exit code).
echo "checking that both renderers run..." >&2
raycsg_trace 1 >/dev/null
pov_trace 1 >/dev/null

for n in $THREADS; do
    [[ "$n" =~ ^[1-9][0-9]*$ ]] || die "THREADS must hold positive integers, found '$n'"
    : >"$tmp/raycsg-trace-$n.txt"
    : >"$tmp/pov-trace-$n.txt"
    for round in $(seq 1 "$ROUNDS"); do
        echo "threads $n, round $round/$ROUNDS..." >&2
        # Flip the order every round.
        if ((round % 2)); then
            order=(raycsg pov)
        else
            order=(pov raycsg)
        fi
        args=()
        for who in "${order[@]}"; do
            args+=(-n "$who" "$("${who}_cmd" "$n")")
        done
        hyperfine -N --style none --warmup 1 --runs 1 \
            --export-json "$tmp/hyperfine-$n-$round.json" "${args[@]}" >/dev/null
        for who in "${order[@]}"; do
            "${who}_trace" "$n" >>"$tmp/$who-trace-$n.txt"
        done
    done
done

# --- the table ------------------------------------------------------------

python3 - "$tmp" "$WIDTH" "$HEIGHT" "$ROUNDS" $THREADS <<'EOF'
import glob, json, statistics, sys

tmp, width, height, rounds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
threads = sys.argv[5:]
pixels = width * height

def whole(n, who):
    """Every hyperfine-timed run of `who` at `n` threads, over all rounds."""
    times = []
    for path in sorted(glob.glob(f"{tmp}/hyperfine-{n}-*.json")):
        for r in json.load(open(path))["results"]:
            if r["command"] == who:
                times += r["times"]
    return times

def trace(n, who):
    return [float(x) for x in open(f"{tmp}/{who}-trace-{n}.txt").read().split()]

print(f"bench1, {width}x{height}, 1 sample per pixel; medians of {rounds} runs each.")
print("s: whole process (hyperfine); trace s: the renderer's own trace time; "
      f"Mray/s: camera rays ({width}x{height}) per trace second, in millions.")
head = ("threads", "raycsg s", "POV s", "POV/raycsg",
        "raycsg trace s", "POV trace s", "POV/raycsg", "raycsg Mray/s", "POV Mray/s")
print("  ".join(f"{h:>{max(len(h), 7)}}" for h in head))
for n in threads:
    rw, pw = statistics.median(whole(n, "raycsg")), statistics.median(whole(n, "pov"))
    rt, pt = statistics.median(trace(n, "raycsg")), statistics.median(trace(n, "pov"))
    # A trace time of 0 (below the reported resolution) has no rate.
    rate = lambda t: f"{pixels / t / 1e6:.2f}" if t > 0 else "inf"
    ratio = lambda a, b: f"{a / b:.2f}" if b > 0 else "inf"
    row = (n, f"{rw:.3f}", f"{pw:.3f}", ratio(pw, rw),
           f"{rt:.3f}", f"{pt:.3f}", ratio(pt, rt), rate(rt), rate(pt))
    print("  ".join(f"{v:>{max(len(h), 7)}}" for v, h in zip(row, head)))
EOF
