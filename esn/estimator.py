"""Estimator conventions shared by the models: parameters, cloning and the not-fitted error.

The models follow scikit-learn's conventions without depending on it: ``__init__`` only stores
its keyword arguments, :meth:`get_params` reads them back from the signature, and
:meth:`set_params` changes them. :func:`sklearn.base.clone` therefore works on them too.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any, Self

import numpy as np

from esn.metrics import nrmse

__all__ = ["NotFittedError", "ParamsMixin", "RegressorMixin", "check_is_fitted", "clone"]


class NotFittedError(ValueError, AttributeError):
    """Raised when a model is used before :meth:`fit` (same bases as scikit-learn's)."""


class ParamsMixin:
    """``get_params`` / ``set_params`` from the ``__init__`` signature (scikit-learn style)."""

    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [
            name
            for name, p in sig.parameters.items()
            if name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
        ]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor arguments as a dict (``deep`` is accepted for scikit-learn)."""
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params: Any) -> Self:
        """Set constructor arguments by name; returns ``self``."""
        valid = self._param_names()
        for name, value in params.items():
            if name not in valid:
                raise ValueError(
                    f"{type(self).__name__} has no parameter {name!r}; valid parameters: {valid}"
                )
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = inspect.signature(type(self).__init__).parameters
        changed = [
            f"{k}={v!r}"
            for k, v in self.get_params().items()
            if defaults[k].default is inspect.Parameter.empty or defaults[k].default != v
        ]
        return f"{type(self).__name__}({', '.join(changed)})"


class RegressorMixin:
    """``score`` for models with ``predict(X_list) -> list``: R^2 = 1 - NRMSE^2 per output,
    averaged over the outputs (scikit-learn's convention that higher is better)."""

    def score(
        self,
        X_list: np.ndarray | Sequence[np.ndarray],
        Y_list: np.ndarray | Sequence[np.ndarray],
    ) -> float:
        """Mean over the outputs of 1 - NRMSE^2 on the pooled sequences."""
        return float(np.mean(1.0 - nrmse(Y_list, self.predict(X_list)) ** 2))


def clone(model: ParamsMixin, **overrides: Any) -> ParamsMixin:
    """A new, unfitted model with the same parameters (and ``overrides`` applied)."""
    return type(model)(**{**model.get_params(), **overrides})


def check_is_fitted(model: object, attribute: str) -> None:
    """Raise :class:`NotFittedError` if ``model`` has no fitted ``attribute``."""
    if not hasattr(model, attribute):
        raise NotFittedError(
            f"this {type(model).__name__} is not fitted yet; call fit(X_list, Y_list) first"
        )
