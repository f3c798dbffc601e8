"""viewseg-train under torchrun: 2 CPU processes (gloo, DistributedDataParallel) end with identical weights."""

import json
import os
import subprocess
import sys
import textwrap

import safetensors.torch
import torch

from viewseg.model.checkpoint import load_checkpoint

# Runs in each torchrun process: trains cpu-tiny for 2 steps, then saves this rank's parameters (the trainer itself
# writes only from rank 0) and the pairs its shard holds.
WORKER = textwrap.dedent("""
    import json, os, sys
    import safetensors.torch
    from viewseg.train import preset, train
    from viewseg.data.pairs import PairDataset
    from viewseg.train.batches import ResumableSampler

    data, out = sys.argv[1], sys.argv[2]
    cfg = preset("cpu-tiny")
    cfg.data.root, cfg.out_dir = data, out
    cfg.optim.steps, cfg.optim.preview_every = 2, 0
    result = train(cfg, progress=False)
    rank = int(os.environ["RANK"])
    params = {k: v.detach().contiguous() for k, v in result.model.named_parameters()}
    safetensors.torch.save_file(params, os.path.join(out, f"rank{rank}.safetensors"))
    shard = list(ResumableSampler(PairDataset(data), 1, int(os.environ["WORLD_SIZE"]), rank, cfg.optim.seed))
    with open(os.path.join(out, f"rank{rank}.json"), "w") as f:
        json.dump({"shard": shard, "loss": [r["loss"] for r in result.history]}, f)
""")


def test_two_process_ddp_on_cpu_gives_identical_weights(tiny_dataset_dir, tmp_path):
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    out = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           str(script), str(tiny_dataset_dir), str(out)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    w0 = safetensors.torch.load_file(out / "rank0.safetensors")
    w1 = safetensors.torch.load_file(out / "rank1.safetensors")
    assert w0.keys() == w1.keys() and len(w0) > 100
    for k in w0:
        assert torch.equal(w0[k], w1[k]), f"ranks differ in {k}"
    s0, s1 = (json.loads((out / f"rank{r}.json").read_text()) for r in (0, 1))
    assert not set(s0["shard"]) & set(s1["shard"])  # each rank trained on its own pairs...
    assert s0["loss"] == s1["loss"] and len(s0["loss"]) == 2  # ...and the logged loss is the mean over ranks
    # only rank 0 wrote the run folder; its checkpoint holds the shared weights and both ranks' RNG states
    ck = load_checkpoint(out)
    assert ck.step == 2 and len(ck.rng) == 2
    assert all(torch.equal(ck.model[k], w0[k]) for k in w0)
    assert not torch.equal(ck.rng[0][0]["torch_cpu"], ck.rng[1][0]["torch_cpu"])  # per-rank ray perturbations
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 2
