"""A per-dimension categorical distribution over {-1, 0, +1} for rsl_rl.

The paper's actions are discrete per dimension: each reference moves by
-eps, 0 or +eps. The MLP emits logits of shape (N, A, 3); samples come back as
float values -1, 0, +1 (rsl_rl stores actions as float32), and ``log_prob``
maps them back to indices.
"""
from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.modules import Distribution
from torch.distributions import Categorical

CHOICES = 3  # {-1, 0, +1}


class _ArgmaxChoice(nn.Module):
    """Export-friendly deterministic action: the most likely choice, as -1, 0, +1."""

    def forward(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return torch.argmax(mlp_output, dim=-1).to(mlp_output.dtype) - 1.0


class TernaryCategorical(Distribution):
    """Independent categorical over {-1, 0, +1} for each of ``output_dim`` dimensions."""

    def __init__(self, output_dim: int) -> None:
        super().__init__(output_dim)
        self._dist: Categorical | None = None
        Categorical.set_default_validate_args(False)

    @property
    def input_dim(self) -> list[int]:
        """Shape the MLP emits: three logits per action dimension."""
        return [self.output_dim, CHOICES]

    def update(self, mlp_output: torch.Tensor) -> None:
        """Set the distribution from the MLP's logits (N, A, 3)."""
        self._dist = Categorical(logits=mlp_output)

    def sample(self) -> torch.Tensor:
        """Draw actions as float -1, 0, +1."""
        return self._dist.sample().float() - 1.0

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        """The most likely choice per dimension, as float -1, 0, +1."""
        return torch.argmax(mlp_output, dim=-1).float() - 1.0

    def as_deterministic_output_module(self) -> nn.Module:
        """The argmax as a module, for export."""
        return _ArgmaxChoice()

    @property
    def probs(self) -> torch.Tensor:
        """Probabilities of -1, 0, +1 per dimension, (N, A, 3)."""
        return self._dist.probs

    @property
    def mean(self) -> torch.Tensor:
        """Expected action value per dimension."""
        values = torch.arange(CHOICES, dtype=self.probs.dtype, device=self.probs.device) - 1.0
        return (self.probs * values).sum(-1)

    @property
    def std(self) -> torch.Tensor:
        """Standard deviation of the action value per dimension."""
        values = torch.arange(CHOICES, dtype=self.probs.dtype, device=self.probs.device) - 1.0
        var = (self.probs * values ** 2).sum(-1) - self.mean ** 2
        return var.clamp_min(0.0).sqrt()

    @property
    def entropy(self) -> torch.Tensor:
        """Entropy summed over dimensions, per environment."""
        return self._dist.entropy().sum(dim=-1)

    @property
    def params(self) -> tuple[torch.Tensor, ...]:
        """The logits, as rsl_rl stores distribution parameters."""
        return (self._dist.logits,)

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        """Log-probability of float actions -1, 0, +1, summed over dimensions."""
        idx = (outputs.round() + 1.0).long().clamp(0, CHOICES - 1)
        return self._dist.log_prob(idx).sum(dim=-1)

    def kl_divergence(self, old_params, new_params) -> torch.Tensor:
        """KL(old || new) between logit sets, summed over dimensions."""
        old = Categorical(logits=old_params[0])
        new = Categorical(logits=new_params[0])
        return torch.distributions.kl_divergence(old, new).sum(dim=-1)
