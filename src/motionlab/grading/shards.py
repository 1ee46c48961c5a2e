"""Shards: the K-th of N deterministic slices of a class, given as ``K/N`` or taken from a Slurm array."""

from __future__ import annotations

import hashlib
import os
import re

__all__ = ["SLURM_VARIABLES", "shard_of", "parse_shard", "shard_from_slurm"]

SLURM_VARIABLES = ("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_MIN", "SLURM_ARRAY_TASK_COUNT")


def shard_of(student: str, shards: int) -> int:
    """The shard (1..shards) a student belongs to: a hash of the folder name, so adding a student moves no one."""
    digest = hashlib.sha256(student.encode("utf-8", "surrogateescape")).digest()
    return int.from_bytes(digest[:8], "big") % shards + 1


def shard_from_slurm(environ=None) -> tuple:
    """(K, N) of this Slurm array task: K counts the tasks from 1 in array order, N is the array's size.

    ``sbatch --array=1-8`` (or ``0-7``, or ``1-15:2``) gives K = 1 ... 8 and N = 8.
    """
    environ = os.environ if environ is None else environ
    expected = (f"--shard auto expects a Slurm array job: {', '.join(SLURM_VARIABLES)} (and optionally "
                f"SLURM_ARRAY_TASK_STEP) set to integers, as `sbatch --array=1-N` sets them")
    missing = [name for name in SLURM_VARIABLES if name not in environ]
    if missing:
        raise ValueError(f"shard: {expected}; {', '.join(missing)} not set")
    try:
        task, first, count = (int(environ[name]) for name in SLURM_VARIABLES)
        step = int(environ.get("SLURM_ARRAY_TASK_STEP", "1"))
    except ValueError:
        shown = ", ".join(f"{name}={environ.get(name)!r}" for name in (*SLURM_VARIABLES, "SLURM_ARRAY_TASK_STEP")
                          if name in environ)
        raise ValueError(f"shard: {expected}; got {shown}") from None
    offset, remainder = divmod(task - first, step) if step > 0 else (-1, 0)
    if count < 1 or remainder or not 0 <= offset < count:
        raise ValueError(f"shard: {expected}, for an array that is one range (`--array=A-B` or `A-B:STEP`); got task "
                         f"{task} of {count} from {first} in steps of {step}")
    return offset + 1, count


def parse_shard(text, environ=None) -> tuple | None:
    """``None``, ``"K/N"`` or ``"auto"`` (from Slurm's array variables) as (K, N)."""
    if text is None:
        return None
    if isinstance(text, tuple):
        text = f"{text[0]}/{text[1]}"
    if str(text).strip() == "auto":
        return shard_from_slurm(environ)
    match = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", str(text))
    if not match or not 1 <= int(match.group(1)) <= int(match.group(2)):
        raise ValueError(f"shard: expected K/N with 1 <= K <= N (e.g. 2/4), or auto under a Slurm array, got {text!r}")
    return int(match.group(1)), int(match.group(2))
