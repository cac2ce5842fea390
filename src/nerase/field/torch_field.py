"""The same voxel field in plain PyTorch: the CUDA path, and a reference for the CPU kernels.

Sampling, contraction, trilinear interpolation (``grid_sample`` with ``align_corners=True`` on
the vertex grid), activations and compositing (``nerase.field.compositing.composite``) follow
``nerase.field.kernels`` exactly, so on equal parameters both give the same renders up to
float rounding (early termination aside: this version marches every step). Autograd gives the
gradients, so it also serves to check the analytic backward of the kernels.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import torch

from nerase.field.compositing import composite
from nerase.field.grid import SH_BASIS, FieldSpec, cell_vertices, contract, march_step, ray_cells, resample_grid
from nerase.field.kernels import SH_C0, SH_C1, SH_C2


def sh_basis(d: torch.Tensor, nb_basis: int) -> torch.Tensor:
    out = [torch.full_like(d[..., 0], SH_C0)]
    if nb_basis > 1:
        x, y, z = d.unbind(-1)
        out += [-SH_C1 * y, SH_C1 * z, -SH_C1 * x]
    if nb_basis > 4:
        x, y, z = d.unbind(-1)
        out += [SH_C2[0] * x * y, SH_C2[1] * y * z, SH_C2[2] * (2 * z * z - x * x - y * y), SH_C2[3] * x * z,
                SH_C2[4] * (x * x - y * y)]
    return torch.stack(out, -1)


def march(origins, dirs, near, far, step: float, r_max: float, max_samples: int):
    """Sample distances as the kernels do: step ``step * max(1, r^2)`` at the step start, sample
    at the middle. Returns t_mid [R,S], delta [R,S] (0 past the ray's end), and the distortion's
    distances s_mid [R,S] and their steps ds [R,S] (``dt / max(1, r^2)``, as the kernels)."""
    t = near.clone()
    s = torch.zeros_like(t)
    mids, deltas, smids, sdeltas = [], [], [], []
    alive = torch.ones_like(t, dtype=torch.bool)
    for _ in range(max_samples):
        p = origins + t[:, None] * dirs
        r = p.abs().amax(-1)
        alive = alive & (t < far) & (r <= r_max)
        if not bool(alive.any()):
            break
        dt = step * torch.clamp(r * r, min=1.0)
        dt = torch.minimum(dt, far - t)
        dt = torch.where(alive, dt, torch.zeros_like(dt))
        ds = dt / torch.clamp(r * r, min=1.0)
        mids.append(t + 0.5 * dt)
        deltas.append(dt)
        smids.append(s + 0.5 * ds)
        sdeltas.append(ds)
        t = t + dt
        s = s + ds
    if not mids:
        z = torch.zeros(len(origins), 1, dtype=origins.dtype, device=origins.device)
        return z, z, z, z
    return torch.stack(mids, 1), torch.stack(deltas, 1), torch.stack(smids, 1), torch.stack(sdeltas, 1)


def render_torch(params: torch.Tensor, spec: FieldSpec, origins, dirs, near, far, occ=None) -> dict:
    """Render rays with a [n^3 * C] parameter tensor. ``occ``: optional occupancy bitfield
    (uint8 [m,m,m]); samples in empty cells are dropped as in the kernels."""
    n, c = spec.resolution, spec.channels
    nb_basis = SH_BASIS[spec.sh_degree]
    step = march_step(spec, n)
    # the sample distances as constants (as in the kernels): ray gradients move the points only
    t_mid, delta, s_mid, ds = march(origins.detach(), dirs.detach(), near, far, step, spec.r_max, spec.max_samples)
    pts = origins[:, None, :] + t_mid[..., None] * dirs[:, None, :]
    xc = contract(pts)
    vol = params.reshape(n, n, n, c).permute(3, 0, 1, 2)[None]  # [1, C, D=ix, H=iy, W=iz]
    coords = (xc / 2.0).flip(-1)  # grid_sample wants (x->W=iz, y->H=iy, z->D=ix) in [-1, 1]
    feats = torch.nn.functional.grid_sample(vol, coords[None, :, :, None, :], mode="bilinear", align_corners=True)
    feats = feats[0, :, :, :, 0].permute(1, 2, 0)  # [R, S, C]
    sigma = torch.nn.functional.softplus(feats[..., 0] + spec.density_shift, beta=1.0, threshold=20.0)
    if occ is not None:
        m = occ.shape[0]
        cell = ((xc + 2.0) * (m / 4.0)).long().clamp(0, m - 1)
        keep = occ[cell[..., 0], cell[..., 1], cell[..., 2]] > 0
        sigma = torch.where(keep, sigma, torch.zeros_like(sigma))
    basis = sh_basis(dirs, nb_basis)[:, None, :]  # [R, 1, B]
    sh = feats[..., 1:].reshape(*feats.shape[:2], 3, nb_basis)
    rgb = torch.sigmoid((sh * basis[:, :, None, :]).sum(-1))
    bg = torch.tensor(spec.background or [0.0, 0.0, 0.0], dtype=rgb.dtype, device=rgb.device)
    vals = torch.cat([rgb, t_mid[..., None]], -1)
    out = composite(sigma, delta, vals, torch.cat([bg, bg.new_zeros(1)]))
    w = out["weights"]
    return {"rgb": out["out"][:, :3], "depth": out["out"][:, 3], "acc": out["acc"], "weights": w,
            "distortion": distortion(w, s_mid, ds)}


def distortion(w: torch.Tensor, s: torch.Tensor, ds: torch.Tensor) -> torch.Tensor:
    """mip-NeRF 360's distortion per ray, ``sum_ij w_i w_j |s_i - s_j| + 1/3 sum_i w_i^2 ds_i``, of
    the weights ``w`` [R,S] at the sorted distances ``s`` [R,S] (intervals ``ds``), in O(S):
    the double sum is ``2 sum_i w_i (s_i W_<i - S_<i)``, W and S the running sums of w and w s."""
    ws = w * s
    w_before = torch.cumsum(w, 1) - w
    ws_before = torch.cumsum(ws, 1) - ws
    return 2.0 * (w * (s * w_before - ws_before)).sum(1) + (w * w * ds).sum(1) / 3.0


class TorchVoxelField:
    """VoxelField's interface on a torch device (CUDA when present): dense Adam, autograd."""

    def __init__(self, spec: FieldSpec, device: str = "cuda"):
        self.spec = spec
        self.device = torch.device(device)
        n, c = spec.resolution, spec.channels
        self.tparams = torch.zeros(n**3 * c, dtype=torch.float32, device=self.device, requires_grad=True)
        self.occ_t = torch.ones((spec.cells,) * 3, dtype=torch.uint8, device=self.device)
        self._graph = None
        self._opt = None

    @property
    def n(self) -> int:
        return self.spec.resolution

    @property
    def occ(self):
        return self.occ_t.cpu().numpy()

    @property
    def params(self):
        return self.tparams.detach().cpu().numpy()

    def state(self) -> dict:
        return {"spec": asdict(self.spec), "params": self.tparams.detach().cpu().clone(), "occ": self.occ_t.cpu()}

    def _t(self, a):
        return torch.as_tensor(a, dtype=torch.float32, device=self.device)

    def render(self, origins, dirs, near, far, chunk: int = 1 << 16, grad: bool = False,
               ray_grad: bool = False, distortion: bool = False) -> dict:
        """Rays and depths in normalized scene units, as :meth:`VoxelField.render` (with
        ``distortion`` the rays' distortion too); with ``grad`` the graph is kept for
        :meth:`backward`, through the rays too with ``ray_grad``."""
        nr = len(origins)
        origins, near, far = self.spec.grid_rays(origins, near, far)
        keys = ("rgb", "depth", "acc", *(("distortion",) if distortion else ()))
        outs = {**{k: [] for k in keys}, "samples": []}
        with torch.set_grad_enabled(grad):
            for s in range(0, nr, chunk):
                e = min(nr, s + chunk)
                o = self._t(origins[s:e]).requires_grad_(grad and ray_grad)
                d = self._t(dirs[s:e]).requires_grad_(grad and ray_grad)
                r = render_torch(self.tparams, self.spec, o, d, self._t(near[s:e]), self._t(far[s:e]), self.occ_t)
                if self.spec.half != 1.0:
                    r["depth"] = r["depth"] * self.spec.half
                if grad:
                    self._graph = {**r, "o": o, "d": d}
                for k in keys:
                    outs[k].append(r[k].detach().cpu().numpy().astype(np.float32))
                outs["samples"].append((r["weights"] > 0).sum(1).cpu().numpy().astype(np.int32))
        return {k: np.concatenate(v) for k, v in outs.items()}

    def render_for_training(self, origins, dirs, near, far, ray_grad: bool = False, distortion: bool = False) -> dict:
        return self.render(origins, dirs, near, far, chunk=len(origins), grad=True, ray_grad=ray_grad,
                           distortion=distortion)

    def backward(self, origins, dirs, near, far, fwd, grad_rgb, grad_depth, grad_acc,
                 ray_grad: bool = False, grad_dist=None) -> np.ndarray | None:
        """As :meth:`VoxelField.backward` (autograd; the same ray gradients with ``ray_grad``, the
        distortion's with ``grad_dist``)."""
        if self._graph is None:
            self.render(origins, dirs, near, far, chunk=len(origins), grad=True, ray_grad=ray_grad,
                        distortion=grad_dist is not None)
        g = self._graph
        outs, grads = [g["rgb"], g["depth"], g["acc"]], [self._t(grad_rgb), self._t(grad_depth), self._t(grad_acc)]
        if grad_dist is not None:
            outs.append(g["distortion"])
            grads.append(self._t(grad_dist))
        torch.autograd.backward(outs, grads)
        self._graph = None
        if not ray_grad:
            return None
        if not g["o"].requires_grad:
            raise ValueError("ray gradients need the training render with ray_grad=True")
        zero = torch.zeros_like(g["o"])
        go = (g["o"].grad if g["o"].grad is not None else zero) / self.spec.half
        gd = g["d"].grad if g["d"].grad is not None else zero
        return torch.cat([go, gd], 1).cpu().numpy().astype(np.float32)

    def reset_optimizer(self) -> None:
        self._opt = None

    def adam(self, cfg, lr_scale: float = 1.0) -> int:
        """Dense Adam with the kernels' per-channel learning rates (TV terms are CPU-only)."""
        if self._opt is None:
            self._opt = torch.optim.Adam([self.tparams], lr=1.0, betas=(cfg.beta1, cfg.beta2), eps=cfg.eps)
            self._lr = torch.full_like(self.tparams, cfg.lr_color).detach()
            self._lr[0 :: self.spec.channels] = cfg.lr_density
        if self.tparams.grad is None:
            return 0
        touched = int((self.tparams.grad != 0).sum())
        before = self.tparams.detach().clone()
        self._opt.step()  # a unit-rate Adam step; scaled per channel below
        with torch.no_grad():
            self.tparams.copy_(before + (self.tparams - before) * self._lr * lr_scale)
        self._opt.zero_grad(set_to_none=True)
        return touched

    def update_occupancy(self) -> float:
        n, c, s = self.n, self.spec.channels, self.spec
        with torch.no_grad():
            dens = torch.nn.functional.softplus(self.tparams.reshape(n, n, n, c)[..., 0] + s.density_shift)
            m = self.occ_t.shape[0]
            pooled = torch.nn.functional.adaptive_max_pool3d(dens[None, None], m)[0, 0]
            step = march_step(s, n)
            centres = (torch.arange(m, device=self.device) + 1.0) * 4.0 / m - 2.0  # outer edge per cell
            rc = torch.maximum(centres.abs(), (centres - 4.0 / m).abs())
            r_axis = torch.where(rc <= 1.0, torch.ones_like(rc), 1.0 / (2.0 - rc).clamp_min(1.0 / s.r_max))
            r = torch.maximum(torch.maximum(r_axis[:, None, None], r_axis[None, :, None]), r_axis[None, None, :])
            self.occ_t = (pooled * step * r.clamp_min(1.0) ** 2 >= s.tau_min).to(torch.uint8)
        return float(self.occ_t.float().mean())

    def prune(self, min_weight: float) -> int:
        """Weight pruning needs the CPU kernels' weight statistics: nothing is pruned here."""
        return 0

    def reset_weights(self) -> None:
        pass

    def revive(self, origins, dirs, near: float, far: float, reopen: bool = True, keep: bool = True) -> int:
        """As :meth:`VoxelField.revive` (nothing is pruned here, so ``keep`` changes nothing: with
        ``reopen`` the cells are occupied and their vertices' raw densities raised to at least the
        starting 0)."""
        cells = ray_cells(self.spec, origins, dirs, near, far)
        if not cells.any() or not reopen:
            return int(cells.sum())
        n, c = self.n, self.spec.channels
        verts = torch.from_numpy(cell_vertices(cells, n).reshape(-1)).to(self.device)
        with torch.no_grad():
            raw = self.tparams.view(n**3, c)
            raw[verts, 0] = raw[verts, 0].clamp_min(0.0)
            self.occ_t[torch.from_numpy(cells).to(self.device)] = 1
        return int(cells.sum())

    def upsample(self, resolution: int) -> None:
        self.refit(resolution, self.spec.center, self.spec.half)

    def refit(self, resolution: int, center, half: float) -> None:
        """As :meth:`VoxelField.refit` (:func:`~nerase.field.grid.resample_grid` on the device)."""
        n, c = self.n, self.spec.channels
        new = self.spec.reframed(resolution, center, half)
        with torch.no_grad():
            g = self.tparams.reshape(n, n, n, c).permute(3, 0, 1, 2)[None]
            up = resample_grid(g, self.spec, new)
            self.tparams = up[0].permute(1, 2, 3, 0).reshape(-1).contiguous().requires_grad_(True)
        self.spec = new
        self.occ_t = torch.ones((new.cells,) * 3, dtype=torch.uint8, device=self.device)
        self._opt = None

    @classmethod
    def from_state(cls, state: dict, device: str = "cuda") -> TorchVoxelField:
        """A field from a checkpoint's ``field`` entry (as saved by either backend) on ``device``."""
        f = cls(FieldSpec(**state["spec"]), device=device)
        f.tparams = state["params"].to(device=f.device, dtype=torch.float32).clone().requires_grad_(True)
        f.occ_t = state["occ"].to(device=f.device, dtype=torch.uint8).clone()
        return f
