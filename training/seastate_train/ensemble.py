"""An ensemble of trained estimators exported as one model with the same inputs and outputs.

Each member is a whole SeaStateModel (its own normalisation, target scale and calibration). The
ensemble's estimate is the members' mean in ln Hs and ln Tp, and its standard deviation that of
the equal-weight mixture of the members' Gaussians (deep ensembles, Lakshminarayanan et al.
2017):

    mu      = (1/M) sum_i mu_i
    sigma^2 = (1/M) sum_i sigma_i^2  +  (1/M) sum_i (mu_i - mu)^2

the second term being the members' disagreement, which grows where the training data said
little. Sector probabilities are the members' mean; the direction is the mean of their unit
vectors, normalised. After combination the ensemble is calibrated like one model
(fit.calibrate): an affine map of ln Hs and ln Tp, a factor on each standard deviation and a
softmax temperature, fitted on windows none of the members trained on.

`raw` gives the combination in the standardised units of the ensemble's own target scale (that
of its first member), so training, calibration and export treat an ensemble as one model.
"""

from __future__ import annotations

import torch
from torch import nn

from .model import SeaStateModel, physical_outputs, register_calibration

PROBABILITY_FLOOR = 1e-12  # ln of a mean probability: never -inf


class SeaStateEnsemble(nn.Module):
    def __init__(self, members: list[SeaStateModel]):
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one member")
        self.members = nn.ModuleList(members)
        first = members[0]
        self.register_buffer("target_mean", first.target_mean.detach().clone())
        self.register_buffer("target_std", first.target_std.detach().clone())
        register_calibration(self)

    @property
    def net(self):
        """The first member's network (for its receptive field: every member reads the same
        window)."""
        return self.members[0].net

    def raw(self, acceleration: torch.Tensor):
        outs = [m(acceleration) for m in self.members]
        hs = torch.stack([torch.log(o[0]) for o in outs])
        tp = torch.stack([torch.log(o[1]) for o in outs])
        hs_std = torch.stack([o[4] for o in outs])
        tp_std = torch.stack([o[5] for o in outs])
        z_hs, s_hs = self._standardised(hs, hs_std, 0)
        z_tp, s_tp = self._standardised(tp, tp_std, 1)
        probabilities = torch.stack([o[2] for o in outs]).mean(dim=0)
        logits = torch.log(probabilities.clamp_min(PROBABILITY_FLOOR))
        sincos = torch.stack([o[3] for o in outs]).mean(dim=0)
        return z_hs, s_hs, z_tp, s_tp, logits, sincos

    def _standardised(self, mu: torch.Tensor, sigma: torch.Tensor, k: int):
        """The mixture's mean and log standard deviation of members' [M, B] log-estimates, in
        the ensemble's standardised units."""
        mean = mu.mean(dim=0)
        var = (sigma ** 2).mean(dim=0) + ((mu - mean) ** 2).mean(dim=0)
        z = (mean - self.target_mean[k]) / self.target_std[k]
        s = 0.5 * torch.log(var) - torch.log(self.target_std[k])
        return z, s

    def forward(self, acceleration: torch.Tensor):
        return physical_outputs(self, self.raw(acceleration))


def members_of(model: nn.Module) -> list[SeaStateModel]:
    """The single models inside `model`: its members, or itself."""
    return list(model.members) if isinstance(model, SeaStateEnsemble) else [model]
