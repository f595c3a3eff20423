"""Array namespaces: the env core's array work on numpy arrays or on torch tensors.

The env core (``envs/batch.py``), the skate kinematics, the action lattice, the IK
modes (the table, and the live modes' batched Newton solver and warm starts) and the
tasks are written once against a small namespace ``xp``. ``NUMPY`` is numpy itself
(every name falls through to the numpy function, so the numpy path runs the very
calls it always ran, bit for bit). :func:`torch_namespace` gives the same names on
torch tensors on one device (most names fall through to torch, whose numpy aliases
such as ``axis=`` match numpy's, and ``linalg.solve`` is the same call on both), plus
the few helpers whose numpy and torch spellings differ. Code that receives arrays
picks the namespace from them with :func:`array_namespace`; constants kept as numpy
arrays (chain constants, index maps, the IK table, the solver's posture) reach the
device once through :meth:`TorchNamespace.const`.
"""
from __future__ import annotations

import sys

import numpy as np


class _Namespace:
    """Names not defined on the class fall through to the module (numpy or torch),
    looked up once and then kept on the instance (an attribute hit afterwards)."""

    _module = np

    def __getattr__(self, name):
        f = getattr(self._module, name)
        object.__setattr__(self, name, f)
        return f


class NumpyNamespace(_Namespace):
    """numpy, with the helpers the torch namespace also has (each the numpy call the
    code made before it had a namespace)."""

    name = "numpy"
    device = None
    is_numpy = True

    @staticmethod
    def const(a: np.ndarray) -> np.ndarray:
        """A constant for this namespace: numpy constants are used as they are."""
        return a

    @staticmethod
    def host(x) -> np.ndarray:
        """``x`` as a numpy array (no copy for numpy)."""
        return np.asarray(x)

    @staticmethod
    def copy(x: np.ndarray) -> np.ndarray:
        """A copy of ``x``."""
        return x.copy()

    @staticmethod
    def astype(x: np.ndarray, dtype) -> np.ndarray:
        """``x`` converted to ``dtype`` (a copy)."""
        return x.astype(dtype)

    @staticmethod
    def norm(x: np.ndarray, axis: int) -> np.ndarray:
        """Euclidean norm along ``axis``."""
        return np.linalg.norm(x, axis=axis)

    @staticmethod
    def amax(x: np.ndarray, axis: int) -> np.ndarray:
        """Largest entry along ``axis``."""
        return x.max(axis=axis)

    @staticmethod
    def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Cross product of (..., 3) arrays."""
        return np.cross(a, b)


NUMPY = NumpyNamespace()


class TorchNamespace(_Namespace):
    """torch on one device, spelled like numpy for the names the env core uses.

    New arrays (``zeros``, ``empty``, ``full``, ``asarray``) are made on ``device``;
    floating constants and converted numpy arrays are float64 (the numpy path's
    precision; the physics state may arrive as float32 and is promoted where it
    meets them)."""

    name = "torch"
    is_numpy = False

    def __init__(self, device):
        import torch

        object.__setattr__(self, "_module", torch)
        object.__setattr__(self, "device", torch.device(device))
        object.__setattr__(self, "_consts", {})

    def __repr__(self) -> str:
        return f"TorchNamespace({str(self.device)!r})"

    def const(self, a):
        """The device copy of a long-lived numpy constant (cached by identity; the
        cache holds ``a`` so its id is not reused). Tensors pass through."""
        if not isinstance(a, np.ndarray):
            return self.asarray(a)
        hit = self._consts.get(id(a))
        if hit is None or hit[0] is not a:
            hit = (a, self._module.as_tensor(np.array(a), device=self.device))  # a copy: a read-only array cannot back a tensor
            self._consts[id(a)] = hit
        return hit[1]

    def asarray(self, x, dtype=None):
        """A tensor on this device (numpy input is converted, a tensor moved if needed; a
        read-only numpy array is copied, since it cannot back a tensor)."""
        if isinstance(x, np.ndarray) and not x.flags.writeable:
            x = np.array(x)
        return self._module.as_tensor(x, dtype=dtype, device=self.device)

    def zeros(self, shape, dtype=None):
        """Zeros on this device (default float64, as numpy)."""
        return self._module.zeros(shape, dtype=dtype or self._module.float64, device=self.device)

    def empty(self, shape, dtype=None):
        """Uninitialised tensor on this device (default float64, as numpy)."""
        return self._module.empty(shape, dtype=dtype or self._module.float64, device=self.device)

    def full(self, shape, value, dtype=None):
        """A tensor of ``value`` on this device (default float64, as numpy)."""
        return self._module.full(shape, value, dtype=dtype or self._module.float64, device=self.device)

    @staticmethod
    def host(x) -> np.ndarray:
        """``x`` as a numpy array on the host (a copy from an accelerator)."""
        return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)

    @staticmethod
    def copy(x):
        """A copy of ``x``."""
        return x.clone()

    @staticmethod
    def astype(x, dtype):
        """``x`` converted to ``dtype``."""
        return x.to(dtype)

    def norm(self, x, axis: int):
        """Euclidean norm along ``axis``."""
        return self._module.linalg.vector_norm(x, dim=axis)

    @staticmethod
    def amax(x, axis: int):
        """Largest entry along ``axis``."""
        return x.amax(dim=axis)

    def cross(self, a, b):
        """Cross product of (..., 3) tensors."""
        return self._module.linalg.cross(a, b, dim=-1)

    def flatnonzero(self, x):
        """Indices of the true (non-zero) entries of a flattened ``x``."""
        return self._module.nonzero(x.reshape(-1)).reshape(-1)

    @staticmethod
    def rint(x):
        """Round half to even (numpy's ``rint``)."""
        return x.round()

    def array(self, x, dtype=None):
        """A copy of ``x`` as a tensor on this device (numpy's ``array``: always a copy)."""
        return self._module.as_tensor(x, dtype=dtype, device=self.device).clone()

    def broadcast_arrays(self, *xs):
        """The tensors broadcast against each other (views, as numpy's)."""
        return self._module.broadcast_tensors(*xs)

    def minimum(self, a, b):
        """Elementwise minimum; either side may be a Python number (NaN propagates)."""
        if not is_tensor(a):
            a, b = b, a
        return self._module.minimum(a, b) if is_tensor(b) else a.clamp(max=b)

    def maximum(self, a, b):
        """Elementwise maximum; either side may be a Python number (NaN propagates)."""
        if not is_tensor(a):
            a, b = b, a
        return self._module.maximum(a, b) if is_tensor(b) else a.clamp(min=b)

    @staticmethod
    def ravel_multi_index(multi_index, dims):
        """Row-major flat index of a tuple of index tensors in a grid of shape ``dims``
        (numpy's ``ravel_multi_index``, without its bounds check)."""
        flat, stride = 0, 1
        for i, n in zip(reversed(multi_index), reversed(tuple(dims))):
            flat = flat + i * stride
            stride *= int(n)
        return flat


_TORCH: dict[str, TorchNamespace] = {}


def torch_namespace(device="cpu") -> TorchNamespace:
    """The torch namespace on ``device`` (one per device, so its constants are shared)."""
    import torch

    key = str(torch.device(device))
    ns = _TORCH.get(key)
    if ns is None:
        ns = _TORCH[key] = TorchNamespace(key)
    return ns


def is_tensor(x) -> bool:
    """Whether ``x`` is a torch tensor (without importing torch: numpy-only code
    never loaded it, so nothing it holds can be a tensor)."""
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def array_namespace(x):
    """The namespace of ``x``: torch on its device for a tensor, else numpy."""
    if is_tensor(x):
        return torch_namespace(x.device)
    return NUMPY


ARRAYS = ("numpy", "torch")


def default_arrays(cfg) -> str:
    """Where the env core of a training run (an ``EnvConfig``) keeps its arrays, chosen
    from the backend: torch on the simulation's device for ``warp`` (its state is
    already there), numpy for the CPU engines (``mujoco``, ``pybullet``). Every system
    and IK mode, live IK (``ik_mode`` 'function' or 'cache') included, runs on both."""
    return cfg.engine.arrays
