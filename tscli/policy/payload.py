"""A `LoadedPolicy` as plain data for a Ray task (the TorchScript module as bytes), and back."""

from __future__ import annotations

import dataclasses
import io

import torch

from tscli.policy.loaded import LoadedPolicy


def policy_payload(policy: LoadedPolicy) -> dict:
    """`policy` as plain data for a task: the TorchScript module as bytes, the rest as is."""
    fields = {f.name: getattr(policy, f.name) for f in dataclasses.fields(policy)}
    module = fields.pop("module")
    if isinstance(module, torch.jit.ScriptModule):
        buf = io.BytesIO()
        torch.jit.save(module, buf)
        fields["module_bytes"] = buf.getvalue()
    else:
        fields["module"] = module  # a plain nn.Module or function: pickled by Ray
    return fields


def policy_from_payload(payload: dict) -> LoadedPolicy:
    """Inverse of `policy_payload`."""
    fields = dict(payload)
    if "module_bytes" in fields:
        fields["module"] = torch.jit.load(io.BytesIO(fields.pop("module_bytes")), map_location="cpu").eval()
    return LoadedPolicy(**fields)
