#!/bin/bash
# ============================================================================================
# Slurm batch script for the stick-slip MD (stickslip: LAMMPS, a plate pulled over grains).
#
#   sbatch examples/slurm/stickslip-md.sbatch                     # MODE=md (default)
#   sbatch --export=ALL,MODE=decks examples/slurm/stickslip-md.sbatch
#
# MODE=md     runs `stickslip md --np N` into $RUN (checkpoints every $RESTART_EVERY steps).
#             On a requeue (preemption, node failure, or the time limit, see --signal) the
#             script starts again and continues with `stickslip md --resume $RUN`.
# MODE=decks  writes the plain LAMMPS decks (`stickslip deck`) and runs them with
#             `mpirun -np N lmp -in ...`, unchanged, no Python in the run itself.
#
# Everything can be set from the environment (sbatch --export=ALL,NAME=value) or edited
# below. The same script runs outside Slurm (bash examples/slurm/stickslip-md.sbatch), with
# NP ranks on this machine; it then never requeues.
# ============================================================================================
#SBATCH --job-name=stickslip-md
#SBATCH --nodes=1                 # the wheel's MPICH: one node is the tested case
#SBATCH --ntasks=8                # MPI ranks (NP below)
#SBATCH --cpus-per-task=1         # one core per rank; OpenMP threads only pay on free cores
#SBATCH --time=04:00:00
#SBATCH --requeue                 # may be requeued; the run then resumes from its checkpoint
#SBATCH --signal=B:TERM@180       # SIGTERM to this script 180 s before the time limit
#SBATCH --open-mode=append        # a requeued job appends to its output file
#SBATCH --output=stickslip-md-%j.out

set -uo pipefail

MODE=${MODE:-md}
NP=${NP:-${SLURM_NTASKS:-2}}
WORK=${WORK:-${SLURM_SUBMIT_DIR:-$PWD}}     # run file, restart files and decks go here
RUN=${RUN:-$WORK/stick_slip.h5}
RESTART_EVERY=${RESTART_EVERY:-200000}    # steps between checkpoints (~16 time units)
# the run: the paper's stick-slip regime (see docs/md.md); units d_p, m_p, sqrt(d_p/g)
OPTIONS=${OPTIONS:-"--V0 0.01 --m 20 --kappa 2.7 --grains 3000 --Lx 100 --t-end 1500 --seed 1"}
# a packing cache that every node sees (the default is ~/.cache/stickslip/md-packings)
CACHE=${CACHE:-$WORK/md-packings}
# the virtual environment with stickslip installed (pip install -e ".[md]")
VENV=${VENV:-$HOME/stickslip/.venv}

# shellcheck disable=SC1091
source "$VENV/bin/activate" || exit 1
cd "$WORK" || exit 1
echo "[$(date -Is)] job ${SLURM_JOB_ID:-local} restart ${SLURM_RESTART_COUNT:-0}: MODE=$MODE NP=$NP"

# Run a command in the background and pass SIGTERM (from Slurm's --signal, scancel, or a
# preemption) on to it: bash runs traps only between commands, so a command in the
# foreground would keep the signal waiting until it ended.
run_forwarding_sigterm() {
    "$@" &
    local child=$!
    trap 'kill -TERM "$child" 2>/dev/null' TERM INT
    wait "$child"              # returns early when the trap has run ...
    local status=$?
    if kill -0 "$child" 2>/dev/null; then
        wait "$child"          # ... so wait for the command's own end
        status=$?
    fi
    trap - TERM INT
    return "$status"
}

if [[ $MODE == decks ]]; then
    # The plain decks run with the lmp of the lammps wheel under the wheel's mpirun (MPICH):
    # `stickslip deck` writes them, LAMMPS alone runs them (series.txt, contacts.dump).
    # With a LAMMPS built on the cluster, use its launcher instead: srun lmp -in in.shear.
    # (A plain run has no checkpoints of its own: a requeued job starts it again.)
    DECKS=${DECKS:-$WORK/decks}
    # shellcheck disable=SC2086
    stickslip deck $OPTIONS -o "$DECKS" || exit 2
    cd "$DECKS" || exit 1
    [[ -f packing.restart ]] || run_forwarding_sigterm mpirun -np "$NP" lmp -in in.prepare \
        -log log.prepare -screen none || exit $?
    run_forwarding_sigterm mpirun -np "$NP" lmp -in in.shear -log log.shear -screen none
    exit $?
fi

# MODE=md. Do not start stickslip under srun or mpirun: `--np N` starts the ranks itself
# (with the wheel's mpirun, which passes SIGTERM on to them).
if [[ -f $RUN ]]; then
    if python -c 'import sys; from analysis import load_run; sys.exit(load_run(sys.argv[1]).complete)' "$RUN"; then
        echo "continuing $RUN from its last checkpoint"
        run_forwarding_sigterm stickslip md --resume "$RUN" --np "$NP" \
            --restart-every "$RESTART_EVERY" --cache "$CACHE"
    else
        echo "$RUN is complete; nothing to do"
        exit 0
    fi
else
    # shellcheck disable=SC2086
    run_forwarding_sigterm stickslip md $OPTIONS --np "$NP" --restart-every "$RESTART_EVERY" \
        --cache "$CACHE" --out "$RUN"
fi
status=$?

# 130/143: stopped by SIGINT/SIGTERM with a checkpoint written; the run file says
# complete = False. Inside Slurm, requeue the job: it starts this script again, which resumes.
if [[ $status -eq 143 || $status -eq 130 ]] && [[ -n ${SLURM_JOB_ID:-} ]]; then
    echo "stopped with a checkpoint; requeueing job $SLURM_JOB_ID"
    scontrol requeue "$SLURM_JOB_ID"
fi
exit "$status"
