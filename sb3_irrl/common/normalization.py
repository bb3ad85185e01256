"""Running statistics shared by the learners: Welford mean/variance and IRRL's online input normalization.

* :class:`WelfordStatistics`: element-wise running mean and unbiased variance in float64 buffers (saved with the
  model's ``state_dict``), one sample or a batch per update.
* :class:`InputNormalizer`: ``(x - mean) / std`` of the policy inputs, learned online as the observations
  arrive, as AVG (Vasan et al. 2024) and streaming-drl (Elsayed et al. 2024) normalize observations. For the
  crowd observation only the ``robot`` and ``humans`` inputs are normalized, never ``base_action`` (the critic adds
  it to the residual in metres per second) nor ``mask``; pedestrian rows share one set of per-feature statistics
  (the rows are exchangeable) and padded rows (``mask == 0``) never enter them and stay zero.
"""

from collections.abc import Iterable

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

__all__ = ["InputNormalizer", "WelfordStatistics"]

TensorObs = torch.Tensor | dict[str, torch.Tensor]


class WelfordStatistics(nn.Module):
    """
    Element-wise running mean and *unbiased* variance (Welford's algorithm), one sample per :meth:`update`.

    ``var = M2 / (n - 1)`` once ``n >= 2``, else 1 (as the reference's ``SampleMeanStd``).

    :param shape: Shape of one sample.
    """

    def __init__(self, shape: tuple[int, ...] = ()) -> None:
        super().__init__()
        self.count: torch.Tensor
        self.mean: torch.Tensor
        self.m2: torch.Tensor
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("m2", torch.zeros(shape, dtype=torch.float64))

    @torch.no_grad()
    def update(self, sample: torch.Tensor | np.ndarray | float) -> None:
        """:param sample: One sample of shape ``shape`` (any float dtype, tensor or array)."""
        if self.mean.device.type == "cpu":  # in place, on NumPy views of the buffers
            x = sample.detach().cpu().numpy() if isinstance(sample, torch.Tensor) else sample
            x = np.asarray(x, dtype=np.float64)
            count, mean, m2 = self.count.numpy(), self.mean.numpy(), self.m2.numpy()
            count += 1.0
            delta = x - mean
            mean += delta / count
            m2 += delta * (x - mean)
            return
        tensor = torch.as_tensor(sample, dtype=torch.float64, device=self.mean.device)
        self.count += 1.0
        delta = tensor - self.mean
        self.mean += delta / self.count
        self.m2 += delta * (tensor - self.mean)

    @torch.no_grad()
    def update_batch(self, samples: torch.Tensor | np.ndarray) -> None:
        """
        Add several samples at once (Chan, Golub and LeVeque's merge of two Welford summaries).

        :param samples: ``(n, *shape)``; ``n = 0`` changes nothing
        """
        n = samples.shape[0]
        if n == 0:
            return
        if self.mean.device.type == "cpu":  # in place, on NumPy views of the buffers (a few microseconds)
            batch = samples.detach().numpy() if isinstance(samples, torch.Tensor) else samples
            batch = np.asarray(batch, dtype=np.float64)
            count, mean, m2 = self.count.numpy(), self.mean.numpy(), self.m2.numpy()
            batch_mean = batch.mean(0)
            total = count + n
            delta = batch_mean - mean
            m2 += np.square(batch - batch_mean).sum(0) + np.square(delta) * (count * n / total)
            mean += delta * (n / total)
            count[...] = total
            return
        values = torch.as_tensor(samples, dtype=torch.float64, device=self.mean.device)
        values_mean = values.mean(0)
        new_count = self.count + n
        shift = values_mean - self.mean
        self.m2 += (values - values_mean).square().sum(0) + shift.square() * (self.count * n / new_count)
        self.mean += shift * (n / new_count)
        self.count.copy_(new_count)

    @property
    def var(self) -> torch.Tensor:
        """Unbiased variance (ones before the second sample)."""
        if self.count < 2:
            return torch.ones_like(self.m2)
        return self.m2 / (self.count - 1.0)

    def numpy_mean_var(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mean, var)`` as float64 arrays (copies)."""
        mean, m2 = self.mean.detach().cpu().numpy(), self.m2.detach().cpu().numpy()
        count = float(self.count)
        return mean.copy(), (m2 / (count - 1.0) if count >= 2 else np.ones_like(m2))


class InputNormalizer(nn.Module):
    """
    Online normalization of policy inputs, ``clip((x - mean) / sqrt(max(var, min_variance)), -clip, clip)``.

    The statistics change only through :meth:`update` (IRRL calls it with each observation it acts on while
    learning, before acting, as streaming-drl's ``NormalizeObservation``), so prediction and evaluation use
    frozen statistics. They are buffers: saved and loaded with the policy.

    :param observation_space: a ``Box`` space (the whole vector is normalized) or a ``Dict`` space
    :param keys: ``Dict`` keys to normalize; a key whose rows are pedestrians (``(M, P)`` with a ``mask (M,)`` key
        in the space) gets per-feature statistics over the valid rows only
    :param mask_key: the key of the validity mask of row-wise keys
    :param min_variance: variance floor (a feature that has been constant so far is not blown up)
    :param clip: bound of the normalized values
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        keys: Iterable[str] | None = None,
        mask_key: str = "mask",
        min_variance: float = 1e-4,
        clip: float = 10.0,
    ) -> None:
        super().__init__()
        if not (min_variance > 0 and np.isfinite(min_variance)):
            raise ValueError(f"min_variance must be a positive finite number, got {min_variance}")
        if not clip > 0:
            raise ValueError(f"clip must be > 0, got {clip}")
        self.min_variance = float(min_variance)
        self.clip = float(clip)
        self.mask_key = mask_key
        self.stats = nn.ModuleDict()
        self.row_keys: set[str] = set()
        if isinstance(observation_space, spaces.Dict):
            if keys is None:
                raise ValueError("InputNormalizer needs the keys to normalize for a Dict observation space")
            self.keys = list(keys)
            for key in self.keys:
                space = observation_space.spaces.get(key)
                if not isinstance(space, spaces.Box):
                    raise ValueError(f"InputNormalizer: observation_space[{key!r}] must be a Box, got {space}")
                if key == mask_key:
                    raise ValueError(f"InputNormalizer: the mask key {mask_key!r} cannot be normalized")
                shape = tuple(space.shape)
                mask_space = observation_space.spaces.get(mask_key)
                if len(shape) == 2 and mask_space is not None and tuple(mask_space.shape or ()) == shape[:1]:
                    self.row_keys.add(key)
                    shape = shape[1:]
                self.stats[key] = WelfordStatistics(shape)
        elif isinstance(observation_space, spaces.Box):
            if keys is not None:
                raise ValueError("InputNormalizer: keys can only be given for a Dict observation space")
            self.keys = []
            self.stats["obs"] = WelfordStatistics(tuple(observation_space.shape))
        else:
            raise ValueError(f"InputNormalizer needs a Box or Dict observation space, got {observation_space}")
        self._refresh()

    def _refresh(self) -> None:
        """Recompute the float32 mean and 1/std that the forward pass uses (after every update and load)."""
        # Non-persistent buffers (not saved: they follow from the statistics), so that torch.func.functional_call
        # can substitute them, e.g. with the stacked statistics of several learners under torch.func.vmap.
        self._affine_names: dict[str, tuple[str, str]] = {}
        for key, stats in self.stats.items():
            assert isinstance(stats, WelfordStatistics)
            inv_std = stats.var.clamp_min(self.min_variance).rsqrt()
            names = (f"affine_mean_{key}", f"affine_inv_std_{key}")
            self.register_buffer(names[0], stats.mean.to(torch.float32), persistent=False)
            self.register_buffer(names[1], inv_std.to(torch.float32), persistent=False)
            self._affine_names[key] = names
        # On the CPU the forward pass's affine tensors are rewritten in place through NumPy views after an update
        self._views: dict[str, tuple[np.ndarray, np.ndarray]] | None = None
        if all(stats.mean.device.type == "cpu" for stats in self.stats.values()):
            buffers = self._buffers
            self._views = {
                key: (buffers[mean_name].numpy(), buffers[inv_std_name].numpy())  # type: ignore[union-attr]
                for key, (mean_name, inv_std_name) in self._affine_names.items()
            }

    @property
    def affine_buffer_names(self) -> list[str]:
        """Names of the (non-persistent) buffers that the forward pass reads: the float32 mean and 1/std per key."""
        return [name for names in self._affine_names.values() for name in names]

    def _refresh_views(self, key: str) -> None:
        assert self._views is not None
        stats = self.stats[key]
        assert isinstance(stats, WelfordStatistics)
        mean, var = stats.numpy_mean_var()
        mean32, inv_std32 = self._views[key]
        mean32[...] = mean
        inv_std32[...] = 1.0 / np.sqrt(np.maximum(var, self.min_variance))

    def _load_from_state_dict(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super()._load_from_state_dict(*args, **kwargs)
        self._refresh()

    def _apply(self, fn, recurse=True):  # type: ignore[no-untyped-def]
        module = super()._apply(fn, recurse)
        self._refresh()
        return module

    def _transform(self, key: str, value: torch.Tensor) -> torch.Tensor:
        mean_name, inv_std_name = self._affine_names[key]
        mean, inv_std = self._buffers[mean_name], self._buffers[inv_std_name]
        return ((value - mean) * inv_std).clamp(-self.clip, self.clip)  # type: ignore[operator]

    @torch.no_grad()
    def update(self, obs: TensorObs) -> None:
        """
        Add a batch of observations to the statistics (padded pedestrian rows left out).

        :param obs: observation tensor(s), batch first
        """
        if not isinstance(obs, dict):
            obs = {"obs": obs}
        fast = self._views is not None
        for key in self.keys or ["obs"]:
            stats = self.stats[key]
            assert isinstance(stats, WelfordStatistics)
            value = obs[key].detach().cpu().numpy()
            if key in self.row_keys:
                valid = obs[self.mask_key].detach().cpu().numpy().reshape(-1) > 0.5
                rows = value.reshape(-1, value.shape[-1])[valid]
            else:
                rows = value.reshape(-1, *stats.mean.shape)
            stats.update_batch(rows)
            if fast:
                self._refresh_views(key)
        if not fast:
            self._refresh()

    def forward(self, obs: TensorObs) -> TensorObs:
        """
        :param obs: observation tensor(s), batch first
        :return: the normalized observation (other keys passed through; padded rows stay zero)
        """
        if not isinstance(obs, dict):
            return self._transform("obs", obs)
        out = dict(obs)
        for key in self.keys:
            normalized = self._transform(key, obs[key])
            if key in self.row_keys:
                normalized = normalized * obs[self.mask_key].unsqueeze(-1)
            out[key] = normalized
        return out
