#!/usr/bin/env bash
# Side-by-side, one-core benchmark: LAMMPS peri/pmb and bond harmonic against `dlsm bench`, on the
# same simple cubic lattice (spacing 0.1 mm, the 18 neighbours at d and sqrt(2) d).
#
# usage: bench/lammps/run.sh [NXxNYxNZ[:STEPS] ...]        (from anywhere)
#
# environment (all optional):
#   SIZES="320x160x1 320x160x10"  sizes when none are given as arguments; NXxNYxNZ:STEPS gives one
#                                 size its own step count
#   STEPS=200        timed steps per round
#   WARMUP=20        untimed LAMMPS warm-up steps (dlsm bench does its own 2 warm-up steps)
#   ROUNDS=3         timed rounds per code and size; the fastest round is kept (as dlsm bench does)
#   LMP=/path/lmp    LAMMPS binary (default: lmp, lmp_serial, lmp_mpi or lmp_stable on PATH;
#                    Debian's `lammps` package is installed when none is found)
#   DLSM_BIN=path    run this dlsm binary (default: `cargo build --release`, then a copy of
#                    target/release/dlsm, i.e. what `cargo run --release --quiet --` runs)
#   DLSM_NO_STATIC=1 pass --no-static to dlsm bench (skip the static preload; same step cost)
#   SKIP="harmonic"  space-separated parts to skip: peri harmonic dlsm
#   OUT_DIR=dir      output folder (default bench/lammps/out)
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
OUT=${OUT_DIR:-$HERE/out}
STEPS=${STEPS:-200}
WARMUP=${WARMUP:-20}
ROUNDS=${ROUNDS:-3}
SKIP=${SKIP:-}
if [ "$#" -gt 0 ]; then SIZE_LIST="$*"; else SIZE_LIST=${SIZES:-"320x160x1 320x160x10"}; fi

die() { echo "run.sh: $*" >&2; exit 1; }
skipped() { case " $SKIP " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }
# One MPI rank, one OpenMP thread, everywhere.
export OMP_NUM_THREADS=1 RAYON_NUM_THREADS=1
# OpenMPI singleton as root: allowed (only mpirun itself refuses root by default).
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1

mkdir -p "$OUT"

# ---------------------------------------------------------------- LAMMPS binary
find_lmp() {
    local c
    for c in lmp lmp_serial lmp_mpi lmp_stable; do
        if command -v "$c" >/dev/null 2>&1; then command -v "$c"; return 0; fi
    done
    return 1
}
need_lammps() { ! skipped peri || ! skipped harmonic; }
if need_lammps; then
    if [ -z "${LMP:-}" ]; then
        if ! LMP=$(find_lmp); then
            echo "run.sh: no LAMMPS binary on PATH; installing Debian's lammps package" >&2
            SUDO=""
            if [ "$(id -u)" -ne 0 ]; then
                command -v sudo >/dev/null 2>&1 || die "not root and no sudo: install lammps by hand (apt-get install lammps) or set LMP"
                SUDO=sudo
            fi
            if ! $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y lammps >"$OUT/apt.log" 2>&1; then
                $SUDO apt-get update >>"$OUT/apt.log" 2>&1 || true
                $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y lammps >>"$OUT/apt.log" 2>&1 \
                    || die "apt-get install lammps failed (see $OUT/apt.log)"
            fi
            LMP=$(find_lmp) || die "lammps installed but no lmp binary found on PATH"
        fi
    fi
    [ -x "$LMP" ] || LMP=$(command -v "$LMP") || die "LMP=$LMP is not executable"
    HELP=$("$LMP" -h 2>&1) || die "$LMP -h failed: $HELP"
    LMP_VERSION=$(printf '%s\n' "$HELP" | grep -m1 'Large-scale Atomic' | sed 's/^.*Simulator - //')
    # The style lists follow "* Pair styles:", "* Bond styles:" ... up to the next "* " header.
    styles() { printf '%s\n' "$HELP" | awk -v h="* $1 styles:" '$0==h{on=1;next} /^\* /{on=0} on' | tr -s ' ' '\n'; }
    printf '%s\n' "$HELP" | sed -n '/^Installed packages:/,/^List of/p' | grep -qw PERI \
        || die "$LMP ($LMP_VERSION) was built without the PERI package: pair_style peri/pmb is missing"
    styles Atom | grep -qx peri  || die "$LMP lacks atom_style peri (PERI package)"
    styles Pair | grep -qx peri/pmb || die "$LMP lacks pair_style peri/pmb (PERI package)"
    styles Pair | grep -qx zero  || die "$LMP lacks pair_style zero"
    styles Bond | grep -qx harmonic || die "$LMP lacks bond_style harmonic (MOLECULE package)"
    styles Atom | grep -qx bond  || die "$LMP lacks atom_style bond (MOLECULE package)"
    echo "LAMMPS: $LMP, version $LMP_VERSION; PERI, peri/pmb, bond harmonic, pair zero present"
fi

# ---------------------------------------------------------------- dlsm binary
if ! skipped dlsm; then
    if [ -n "${DLSM_BIN:-}" ]; then
        [ -x "$DLSM_BIN" ] || die "DLSM_BIN=$DLSM_BIN is not executable"
        DLSM=("$DLSM_BIN")
        echo "dlsm: $DLSM_BIN (given)"
    else
        # Build once (`cargo build --release`; cargo waits if another build holds the lock), then
        # run a copy of that binary for every size: the same as `cargo run --release --quiet --`,
        # but a rebuild of the shared tree halfway through cannot change the code between sizes.
        command -v cargo >/dev/null 2>&1 || die "cargo not found (or set DLSM_BIN)"
        echo "building dlsm (cargo build --release; waits if another cargo holds the lock)..."
        (cd "$ROOT" && cargo build --release --quiet) || die "cargo build --release failed"
        cp "$ROOT/target/release/dlsm" "$OUT/dlsm.bin"
        DLSM=("$OUT/dlsm.bin")
        rev=$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown)
        dirty=$(git -C "$ROOT" status --porcelain -- src Cargo.toml Cargo.lock build.rs 2>/dev/null | wc -l)
        echo "dlsm: target/release/dlsm at $rev$( [ "$dirty" -gt 0 ] && echo " + $dirty uncommitted change(s) under src/ etc."), copied to $OUT/dlsm.bin"
    fi
    DLSM_EXTRA=()
    if [ "${DLSM_NO_STATIC:-0}" = 1 ]; then DLSM_EXTRA+=(--no-static); fi
fi

# ---------------------------------------------------------------- helpers
# Exact bond count of an nx x ny x nz simple cubic box with the 18-neighbour stencil.
expected_bonds() {
    local x=$1 y=$2 z=$3
    echo $(( (x-1)*y*z + x*(y-1)*z + x*y*(z-1)
           + 2*((x-1)*(y-1)*z + (x-1)*y*(z-1) + x*(y-1)*(z-1)) ))
}

# Run one LAMMPS input; print "ms_per_step" (fastest timed round) on stdout, notes on stderr.
run_lammps() {
    local kind=$1 nx=$2 ny=$3 nz=$4 steps=$5
    local tag="${kind}_${nx}x${ny}x${nz}" log="$OUT/${kind}_${nx}x${ny}x${nz}.log"
    local t0 t1
    t0=$(date +%s.%N)
    if ! "$LMP" -nocite -echo none -screen none -log "$log" -in "$HERE/$kind.in" \
            -var nx "$nx" -var ny "$ny" -var nz "$nz" \
            -var steps "$steps" -var warmup "$WARMUP" -var rounds "$ROUNDS" >"$OUT/$tag.stdout" 2>&1; then
        echo "run.sh: LAMMPS $kind failed; end of $log:" >&2
        tail -n 15 "$log" >&2 || cat "$OUT/$tag.stdout" >&2
        return 1
    fi
    t1=$(date +%s.%N)
    local partners
    partners=$(grep -m1 '^PARTNERS' "$log" | sed 's/^PARTNERS //') || partners="(no PARTNERS line)"
    echo "  LAMMPS $kind ${nx}x${ny}x${nz}: $partners (exact bonds $(expected_bonds "$nx" "$ny" "$nz")); wall incl. setup $(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.1f", b-a}') s" >&2
    grep -q 'on 1 procs' "$log" || echo "  WARNING: $log: not a 1-rank run" >&2
    grep -q 'x 1 OpenMP threads' "$log" || echo "  WARNING: $log: not 1 OpenMP thread" >&2
    # Loop time lines after each TIMED_RUN_BEGIN marker; also the neighbour rebuilds in those runs.
    awk -v tag="$kind" '
        /^TIMED_RUN_BEGIN/ { timed = 1; next }
        timed && /^Loop time of/ { ms = $4 / $9 * 1e3; n++; all = all sprintf(" %.3f", ms)
                                   if (best == "" || ms < best) best = ms }
        timed && /^Neighbor list builds =/ { builds += $5; timed = 0 }
        END {
            if (n == 0) { print "no timed Loop time line" > "/dev/stderr"; exit 1 }
            printf "  LAMMPS %s rounds ms/step:%s; neighbour rebuilds in timed runs: %d\n", tag, all, builds > "/dev/stderr"
            if (builds > 0) print "  WARNING: neighbour list rebuilt during the timed run" > "/dev/stderr"
            printf "%.4f\n", best
        }' "$log"
}

run_dlsm() {
    local nx=$1 ny=$2 nz=$3 steps=$4
    local csv="$OUT/dlsm_${nx}x${ny}x${nz}.csv"
    local t0 t1
    t0=$(date +%s.%N)
    (cd "$ROOT" && "${DLSM[@]}" bench --sizes "${nx}x${ny}x${nz}" --threads 1 --steps "$steps" \
        --rounds "$ROUNDS" --csv "$csv" ${DLSM_EXTRA[@]+"${DLSM_EXTRA[@]}"}) >"$OUT/dlsm_${nx}x${ny}x${nz}.stdout" 2>&1 || {
        echo "run.sh: dlsm bench failed:" >&2; cat "$OUT/dlsm_${nx}x${ny}x${nz}.stdout" >&2; return 1; }
    t1=$(date +%s.%N)
    sed 's/^/  dlsm | /' "$OUT/dlsm_${nx}x${ny}x${nz}.stdout" >&2
    echo "  dlsm ${nx}x${ny}x${nz}: wall incl. setup $(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.1f", b-a}') s" >&2
    # header: particles,bonds,threads,ms_per_step,bond_steps_per_s,bytes_per_particle
    awk -F, 'NR > 1 && $3 == 1 { print $4; found = 1; exit } END { if (!found) exit 1 }' "$csv" \
        || { echo "run.sh: no 1-thread row in $csv" >&2; return 1; }
}

# ---------------------------------------------------------------- the runs
CSV="$OUT/compare.csv"
echo "particles,lammps_peri_ms_per_step,lammps_harmonic_ms_per_step,dlsm_ms_per_step,threads" >"$CSV"
ROWS=()
for tok in $SIZE_LIST; do
    size=${tok%%:*}
    steps=$STEPS
    if [ "$tok" != "$size" ]; then steps=${tok#*:}; fi
    IFS=x read -r nx ny nz <<<"$size"
    [[ "$nx" =~ ^[0-9]+$ && "$ny" =~ ^[0-9]+$ && "${nz:-}" =~ ^[0-9]+$ && "$steps" =~ ^[0-9]+$ ]] \
        || die "bad size \`$tok\` (want NXxNYxNZ or NXxNYxNZ:STEPS)"
    sites=$((nx*ny*nz))
    echo "== ${size} (${sites} sites), ${steps} steps x ${ROUNDS} rounds, 1 thread =="
    peri=NA; harm=NA; dl=NA
    skipped peri     || peri=$(run_lammps peri "$nx" "$ny" "$nz" "$steps") || peri=NA
    skipped harmonic || harm=$(run_lammps harmonic "$nx" "$ny" "$nz" "$steps") || harm=NA
    skipped dlsm     || dl=$(run_dlsm "$nx" "$ny" "$nz" "$steps") || dl=NA
    echo "$sites,$peri,$harm,$dl,1" >>"$CSV"
    ROWS+=("$size $sites $peri $harm $dl")
done

echo
echo "one core (1 MPI rank, 1 OpenMP thread / 1 dlsm thread); fastest of $ROUNDS rounds; ms per step"
printf '%-12s %9s %14s %16s %13s %12s\n' size sites peri/pmb harmonic dlsm peri/dlsm
for r in "${ROWS[@]}"; do
    # shellcheck disable=SC2086
    set -- $r
    ratio=$(awk -v p="$3" -v d="$5" 'BEGIN { if (p == "NA" || d == "NA" || d == 0) print "NA"; else printf "%.2f", p / d }')
    printf '%-12s %9s %14s %16s %13s %12s\n' "$1" "$2" "$3" "$4" "$5" "$ratio"
done
echo "csv: $CSV (logs in $OUT)"
