#!/usr/bin/env bash
# GPU smoke test: every stage of sarl on --device cuda on tiny data, then the fit-repr
# throughput benchmark on the GPU. Meant to finish in under 5 minutes on one GPU; exits
# non-zero on the first failure (set -e, each step under a time limit), and at once, with one
# line, when torch sees no CUDA device.
#
#     bash benchmarks/gpu_smoke.sh            # from the repository root, with sarl installed
#     GPU_SMOKE_DEVICE=cpu bash benchmarks/gpu_smoke.sh   # the same commands on CPU, to check
#                                                         # the script itself (slow, no limits)
#
# Covered: collect (maze6, robot3); fit-repr for all five methods on maze6 (precision auto), sarl
# with --precision bf16 --compile on robot3 frames; fit-policy td3 on the sarl and dqn on the mdp-h
# representation (the frozen encoder and the latent MLPs run on the GPU); plot pca and plot
# curves; benchmarks/repr_limit.py --device cuda.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
python="${PYTHON:-python}"
device="${GPU_SMOKE_DEVICE:-cuda}"

if ! "$python" -c "import torch, sarl_cli" 2>/dev/null; then
    echo "gpu_smoke: $python cannot import torch and sarl_cli (activate the environment, or set PYTHON)" >&2
    exit 2
fi
if [ "$device" = cuda ] && ! "$python" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)"; then
    echo "gpu_smoke: torch sees no CUDA device ($("$python" -c 'import torch; print(torch.__version__)')); nothing was run" >&2
    exit 2
fi
if [ "$device" = cuda ]; then
    "$python" -c "import torch; print('gpu_smoke:', torch.cuda.get_device_name(0), 'torch', torch.__version__)"
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
started=$SECONDS

step() {  # step LIMIT_SECONDS COMMAND...: run one stage, fail the script if it fails or hangs
    local limit=$1
    shift
    [ "$device" = cuda ] || limit=0  # a CPU dry run is slower: no time limit
    echo "--- $* ($((SECONDS - started)) s so far)"
    if ! timeout "$limit" "$@"; then
        echo "gpu_smoke: FAILED (exit or timeout after ${limit} s): $*" >&2
        exit 1
    fi
}

step 60 sarl collect --env maze6 --samples 600 --out maze6.zarr
step 60 sarl collect --env robot3 --samples 300 --out robot3.zarr
for method in sarl mdp-h d-mdp jsae jsae-c; do
    step 60 sarl fit-repr --method "$method" --data maze6.zarr --epochs 2 --device "$device" \
        --out "repr/maze6-$method.pt"
done
step 240 sarl fit-repr --method sarl --data robot3.zarr --epochs 1 --precision bf16 --compile \
    --device "$device" --out repr/robot3-sarl.pt  # the limit leaves the compilation time
"$python" - "$device" <<'EOF'
import json, sys
meta = json.load(open("repr/maze6-sarl.pt.json"))
if meta["device"].split(":")[0] != sys.argv[1]:
    sys.exit(f"gpu_smoke: fit-repr trained on {meta['device']}, not {sys.argv[1]}")
EOF
step 90 sarl fit-policy --algo td3 --repr repr/maze6-sarl.pt --steps 300 --seeds 2 \
    --eval-every 150 --device "$device" --out policy/td3
step 90 sarl fit-policy --algo dqn --repr repr/maze6-mdp-h.pt --steps 300 --seeds 2 \
    --eval-every 150 --device "$device" --out policy/dqn
step 60 sarl plot pca repr/maze6-sarl.pt --data maze6.zarr --out figures
step 60 sarl plot curves policy/td3 policy/dqn --out figures
step 300 "$python" "$here/repr_limit.py" --device "$device" --steps 4 --transitions 1000 \
    --only robot3  # eager and compiled, fp32 and bf16: four cases, two compilations
echo "gpu_smoke: all stages passed in $((SECONDS - started)) s"
