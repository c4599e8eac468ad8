"""Executes a notebook of ``notebooks/`` in a fresh kernel (for the tests that run them)."""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent


def execute(name: str, cwd: Path, env: dict[str, str] | None = None) -> nbformat.NotebookNode:
    """``notebooks/name`` executed with ``cwd`` as its working directory and ``env`` added to
    the environment (restored afterwards)."""
    book = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    old = dict(os.environ)
    os.environ.update(env or {})
    try:
        NotebookClient(book, timeout=600, kernel_name="python3",
                       resources={"metadata": {"path": str(cwd)}}).execute()
    finally:
        os.environ.clear()
        os.environ.update(old)
    return book


def outputs(book: nbformat.NotebookNode, kind: str) -> list:
    """Every output of type ``kind`` (``stream``, ``display_data``, ``error``, ...)."""
    return [o for cell in book.cells if cell.cell_type == "code" for o in cell.outputs
            if o.output_type == kind]
