# _outputs.py - output files written together, atomically, or not at all
"""Staged output files: temporary files in the target folders, renamed at the end.

The one mechanism by which the package writes result files (the command
line's JSON, figures, tables and archives; the diagnosis study's writers):
a failure leaves no partial output and never truncates an existing file.
"""

import json
import os
import tempfile

import numpy as np

__all__ = []


def json_default(obj):
    """Serialise numpy arrays and scalars for :func:`json.dumps`."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


class StagedOutputs:
    """A command's output files, staged and written together at the end.

    Each file is first written to a temporary file in its target folder
    (``.ncsftc-*``); :meth:`commit` renames them all into place, so a
    command that fails leaves no partial output and never truncates an
    existing file.  With `create_folders` a missing folder (the command
    line's ``--out``) is created, and removed again if the command fails
    before writing into it; without, a missing folder is an error.
    """

    def __init__(self, create_folders=True):
        self._staged, self._made = [], []
        self._create = create_folders

    def _temp(self, path):
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            if not self._create:
                raise FileNotFoundError(f"no such folder: {folder!r}")
            os.makedirs(folder)
            self._made.append(folder)
        suffix = os.path.splitext(path)[1]
        fd, tmp = tempfile.mkstemp(prefix='.ncsftc-', suffix=suffix, dir=folder)
        os.close(fd)
        self._staged.append((tmp, os.fspath(path)))
        return tmp

    def text(self, path, text):
        """Stage `text` for the file `path`."""
        with open(self._temp(path), 'w', encoding='utf-8') as fh:
            fh.write(text)

    def json(self, path, data):
        """Stage `data` as JSON (serialised first: an error writes nothing)."""
        if path is not None:
            self.text(path, json.dumps(data, indent=2, default=json_default)
                      + '\n')

    def npz(self, path, **arrays):
        """Stage arrays as an ``.npz`` archive written to exactly `path`."""
        with open(self._temp(path), 'wb') as fh:
            np.savez(fh, **arrays)

    def figure(self, fig, path, **kwargs):
        """Stage a matplotlib figure (format from the file's extension)."""
        fmt = os.path.splitext(path)[1].lstrip('.') or 'png'
        fig.savefig(self._temp(path), format=fmt, **kwargs)

    def file(self, src, path):
        """Stage the existing file `src` (moved into place at commit)."""
        os.replace(src, self._temp(path))

    def commit(self):
        """Rename every staged file into place."""
        umask = os.umask(0)
        os.umask(umask)
        for tmp, final in self._staged:
            os.chmod(tmp, 0o666 & ~umask)
            os.replace(tmp, final)
        self._staged, self._made = [], []

    def discard(self):
        """Remove the staged files (and the folders made for them)."""
        for tmp, _ in self._staged:
            if os.path.exists(tmp):
                os.remove(tmp)
        for folder in reversed(self._made):
            if os.path.isdir(folder) and not os.listdir(folder):
                os.rmdir(folder)
        self._staged, self._made = [], []

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is None:
            self.commit()
        else:
            self.discard()
        return False
