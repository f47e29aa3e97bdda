"""What the global optimization does, term by term, on the VALIDATION clips (issue 12's diagnosis).

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/glamr_optim_terms.py runs/glamr/data/train \
        [--predictor truth|perturbed|network] [--all]

``--all`` uses every sequence of the folder (e.g. a noise-free copy of the validation clips) instead of the
validation clips of a training folder. The trajectory predictor is the controlled one of
``glamr_optim_check.py``. Prints the energy terms (summed over sequences) at the initialization, at the truth
(true trajectory and cameras, in the predictor's world gauge), after each stage, the camera errors against
the true cameras (centre in m, rotation in degrees; all frames and visible frames) before and after, and the
G-MPJPE before and after. The optimization is the one of :func:`anima.glamr.optimize.optimize`, written out
to keep the cameras it returns.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import torch
from glamr_optim_check import controlled_ego

from anima.glamr.benchmark import load_split
from anima.glamr.config import OptimConfig
from anima.glamr.evaluate import score
from anima.glamr.geometry import ego_to_global, matrix_to_6d, rot6d_to_matrix, rot_z
from anima.glamr.optimize import (
    _ego_angle_form,
    _ego_from_angle_form,
    _energy,
    _freeze_gauge,
    energy,
    initial_cameras,
    stack_problems,
)
from anima.glamr.pipeline import Models, Result, _problem, infill_samples, root_frame_joints
from anima.glamr.train import split_train_val
from anima.motion.rotations import heading_angle, matrix_to_quat


def pad_stack(xs: list[np.ndarray]) -> np.ndarray:
    t = max(len(x) for x in xs)
    return np.stack([np.concatenate([x, np.repeat(x[-1:], t - len(x), 0)]) for x in xs])


def true_cameras_in_gauge(seq) -> tuple[np.ndarray, np.ndarray]:
    """The true cameras in the world frame of a trajectory that starts at xy 0, heading 0 (the predictor's)."""
    phi0 = heading_angle(seq["gt_root_quat"][0].astype(np.float64))
    p0 = np.array([*seq["gt_root_pos"][0, :2], 0.0])
    rot, trans = seq["cam_rot"].astype(np.float64), seq["cam_trans"].astype(np.float64)
    return rot @ rot_z(np.array(phi0)), trans + rot @ p0


def camera_errors(rot, trans, gt_rot, gt_trans, valid, visible) -> str:
    centre = -np.einsum("btji,btj->bti", rot, trans)
    gt_centre = -np.einsum("btji,btj->bti", gt_rot, gt_trans)
    dist = np.linalg.norm(centre - gt_centre, axis=-1)
    cos = (np.einsum("btji,btjk->btik", rot, gt_rot).diagonal(axis1=-2, axis2=-1).sum(-1) - 1) / 2
    angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    return (f"centre {dist[valid].mean():.3f} m (visible {dist[visible].mean():.3f}), "
            f"rotation {angle[valid].mean():.2f} deg (visible {angle[visible].mean():.2f})")


def rounded(terms: dict[str, float]) -> dict[str, float]:
    return {k: round(v, 3) for k, v in terms.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("data")
    parser.add_argument("--predictor", choices=("truth", "perturbed", "network"), default="truth")
    parser.add_argument("--all", action="store_true", help="every sequence of the folder, not its validation clips")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = OptimConfig()
    seqs = load_split(args.data)
    seqs = seqs if args.all else split_train_val(seqs, 10)[1]
    models = Models.load(None)
    angles = [infill_samples(s, models, "infiller", 1, 0) for s in seqs]
    probs, rots, transes, gt_rots, gt_transes, gt_egos = [], [], [], [], [], []
    for s, a in zip(seqs, angles, strict=True):
        pred = controlled_ego(s, args.predictor, models, a).float()
        probs.append(_problem(s, root_frame_joints(s, a[:1]), pred[:1]))
        pos0, rot0 = ego_to_global(pred[0].double())
        r, t = initial_cameras(pos0.numpy(), rot0.numpy(), s["est_root_pos"], s["est_root_quat"], s["visible"])
        rots.append(r)
        transes.append(t)
        gr, gt = true_cameras_in_gauge(s)
        gt_rots.append(gr)
        gt_transes.append(gt)
        gt_egos.append(controlled_ego(s, "truth", models, a).float())
    batch = stack_problems(probs)
    rot0, trans0, gt_rot, gt_trans = (pad_stack(x) for x in (rots, transes, gt_rots, gt_transes))
    valid, visible = batch.valid.numpy() > 0, batch.visible.numpy() > 0
    gt_batch = stack_problems([dataclasses.replace(p, ego=e) for p, e in zip(probs, gt_egos, strict=True)])

    def terms_at(ego, rot, trans) -> dict[str, float]:
        return rounded(energy(cfg, batch, _ego_angle_form(ego), torch.tensor(matrix_to_6d(rot)).float(),
                              torch.tensor(trans).float())[1])

    def g_mpjpe(egos: torch.Tensor) -> float:
        results = []
        for row, (s, a) in enumerate(zip(seqs, angles, strict=True)):
            pos, rot = ego_to_global(egos[row, : s.num_frames].double())
            results.append(Result(pos[None].numpy(), matrix_to_quat(rot[None].numpy()), a))
        return round(score(seqs, results, 0.0).metrics["g_mpjpe"], 1)

    print("terms at init:", terms_at(batch.ego, rot0, trans0))
    print("terms at the truth:", terms_at(gt_batch.ego, gt_rot, gt_trans))
    print("cameras at init:", camera_errors(rot0, trans0, gt_rot, gt_trans, valid, visible))
    traj = {k: v.detach().clone().requires_grad_(True) for k, v in _ego_angle_form(batch.ego).items()}
    pos0, root0 = ego_to_global(batch.ego)
    rc, tc = torch.tensor(rot0).float(), torch.tensor(trans0).float()
    rel6 = torch.as_tensor(matrix_to_6d((rc @ root0).numpy())).requires_grad_(True)
    rel_pos = (torch.einsum("btij,btj->bti", rc, pos0) + tc).requires_grad_(True)
    for name, params, lr, iters in (("stage 1", [rel6, rel_pos], cfg.lr_cam, cfg.iters_cam),
                                    ("stage 2", [rel6, rel_pos, *traj.values()], cfg.lr_all, cfg.iters_all)):
        opt = torch.optim.Adam(params, lr=lr)
        for step in range(iters + 1):
            pos, root = ego_to_global(_ego_from_angle_form(traj))
            rel_rot = rot6d_to_matrix(rel6)
            total, terms = _energy(cfg, batch, traj, pos, rel_rot, rel_pos, rel_rot @ root.transpose(-1, -2))
            if step == iters:  # the energy after the last step
                break
            opt.zero_grad()
            total.backward()
            _freeze_gauge(traj)
            opt.step()
        print(f"terms after {name}:", rounded(terms), "total", round(float(total), 2))
    cam_rot = (rel_rot @ root.transpose(-1, -2)).detach()
    cam_trans = (rel_pos - torch.einsum("btij,btj->bti", cam_rot, pos)).detach()
    print("cameras after:", camera_errors(cam_rot.double().numpy(), cam_trans.double().numpy(), gt_rot, gt_trans,
                                          valid, visible))
    ego = _ego_from_angle_form({k: v.detach() for k, v in traj.items()})
    print("g_mpjpe before", g_mpjpe(batch.ego), "after", g_mpjpe(ego), "truth", g_mpjpe(gt_batch.ego))


if __name__ == "__main__":
    main()
