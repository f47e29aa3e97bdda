"""Issue 11: the sampler KL summed over K, fresh inference noise per batch, the variety loss at the configured
K, the validation-chosen checkpoint and patience, and ``--data DIR`` on a plain folder of files."""

from __future__ import annotations

import json

import pytest
import torch

from anima.checkpoint import load_checkpoint
from anima.traj import losses
from anima.traj import train as train_module
from anima.traj.__main__ import main as traj_main
from anima.traj.batching import collate
from anima.traj.config import TrainConfig
from anima.traj.data import load_folder
from anima.traj.inference import Forecast, Score
from anima.traj.model import AgentFormer, TrajectorySampler, diag_gaussian_kl
from anima.traj.train import stage1_loss, stage2_loss, train
from tests.traj.conftest import TINY, walkers, write_track_file


def test_sampler_kl_sums_the_maps_per_agent_then_floors():
    # K = 2 maps, one scene of 2 real agents and 1 padded slot
    kl_maps = torch.tensor([[[3.0, 5.0, 100.0]], [[4.0, 7.0, 100.0]]])
    valid = torch.tensor([[True, True, False]])
    # per agent 3 + 4 = 7 and 5 + 7 = 12, mean over the real agents 9.5 (the mean over K would give 4.75)
    assert losses.sampler_kl(kl_maps, valid, floor=2.0).item() == pytest.approx(9.5)
    assert losses.sampler_kl(kl_maps, valid, floor=10.0).item() == pytest.approx(10.0)


def _batch(synthetic_scene):
    windows = load_folder(synthetic_scene / "eth" / "train")[:3]
    return collate(windows)


def test_stage2_loss_reports_the_summed_kl(synthetic_scene):
    torch.manual_seed(0)
    model, sampler = AgentFormer(TINY).eval(), TrajectorySampler(TINY, 5)
    batch = _batch(synthetic_scene)
    cfg = TrainConfig(stage=2, num_samples=5, sampler_kl_floor=0.0)
    _, terms = stage2_loss(model, sampler, batch, cfg)
    with torch.no_grad():
        _, context, _ = model.encode_past(batch.obs, batch.valid)
        b, n = batch.valid.shape
        mu_p, lv_p = model.prior(context, n)
        _, a, bias = sampler(context.view(b, -1, n, context.shape[-1]).mean(dim=1), None)
        per_map = diag_gaussian_kl(bias, torch.log(a**2 + 1e-8), mu_p[None], lv_p[None])  # [K, B, N]
    w = batch.valid.float()
    expected = ((per_map.sum(0) * w).sum(1) / w.sum(1)).mean()
    assert terms["kl"] == pytest.approx(expected.item(), rel=1e-5)
    assert terms["kl"] > 4 * ((per_map.mean(0) * w).sum(1) / w.sum(1)).mean().item()  # not the mean over K


def test_inference_noise_differs_across_batches_and_repeats_with_the_seed(synthetic_scene):
    torch.manual_seed(0)
    model = AgentFormer(TINY)
    batch = collate(load_folder(synthetic_scene / "eth" / "test")[:2], with_future=False)
    fc = Forecast(model, None, seed=3)
    first, second = fc(batch.obs, batch.valid, 4), fc(batch.obs, batch.valid, 4)
    assert not torch.allclose(first, second)  # the next batch gets new noise, not the same draws again
    again = Forecast(model, None, seed=3)(batch.obs, batch.valid, 4)
    torch.testing.assert_close(first, again)


def test_variety_loss_uses_the_configured_number_of_samples(synthetic_scene, monkeypatch):
    assert TrainConfig().variety_samples == 20
    torch.manual_seed(0)
    model = AgentFormer(TINY)
    seen = []
    decode = model.decode
    monkeypatch.setattr(model, "decode", lambda z, *a: seen.append(z.shape[0]) or decode(z, *a))
    stage1_loss(model, _batch(synthetic_scene), TrainConfig())
    assert seen == [1 + 20]  # the posterior sample and 20 prior samples in one decoding


def test_best_validation_checkpoint_and_patience(tmp_path, synthetic_scene, monkeypatch):
    scores = iter([1.0, 0.5, 0.8, 0.9, 0.7, 0.6])  # best after epoch 2, then 2 epochs without improvement
    monkeypatch.setattr(train_module, "evaluate", lambda *a, **k: Score(next(scores), 0.0, 1, 1, 4, 0.0))
    windows = {s: load_folder(synthetic_scene / "eth" / s) for s in ("train", "val")}
    cfg = TrainConfig(stage=1, epochs=6, patience=2, agents_per_batch=16, variety_samples=2, train_stride=4,
                      val_windows=2)
    out = tmp_path / "run"
    train(cfg, TINY, out, windows=windows, progress=False)
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == [1, 2, 3, 4]  # stopped by patience, not at epoch 6
    best = load_checkpoint(out / "stage1_best.ckpt")
    assert best["epoch"] == 2 and best["best_val"] == 0.5
    final = load_checkpoint(out / "stage1.ckpt")
    assert final["done"] and not torch.equal(final["model"]["out_head.0.weight"], best["model"]["out_head.0.weight"])
    from anima.traj.commands import resolve_checkpoint

    assert resolve_checkpoint(out, "eth").name == "stage1_best.ckpt"


def test_eval_data_dir_reads_a_plain_folder_of_files(tmp_path, capsys):
    folder = tmp_path / "unseen"
    folder.mkdir()
    write_track_file(folder / "street.txt", walkers(3, 25, seed=7))
    assert traj_main(["eval", "--scene", "univ", "--model", "cv", "--data", str(folder), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["items"] == 3 * (25 - 20 + 1) and result["ade"] < 0.5  # straight walkers, 2 cm noise
