"""The gradient of the soft loss: ``jax.value_and_grad(soft.soft_loss)``, as ``loss_and_grad``
(what ``loop`` calls, on a batch's ``step_data``). How: docs/learning.md ("Gradients")."""

from .soft import StepData as StepData
from .soft import loss_and_grad as loss_and_grad
from .soft import step_data as step_data
