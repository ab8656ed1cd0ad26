# _outputs.py - output files written together, atomically, or not at all
"""Staged output files: temporary files in the target folders, renamed at the end.

The one mechanism by which the package writes result files (the command
line's JSON, figures, tables and archives; the diagnosis study's writers):
a failure leaves no partial output and never truncates an existing file.

JSON is strict (RFC 8259): a non-finite number (NaN, infinity) is written
as ``null``.  A path that is a symbolic link is written through: the link
stays, its target is replaced.  A file that exists keeps its permission
bits; a new file gets ``0666`` less the umask.
"""

import json
import os
import stat
import tempfile

import numpy as np

from ._validation import finite_or_none

__all__ = []


def json_default(obj):
    """Serialise numpy arrays and scalars for :func:`json.dumps`."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def dumps(data):
    """`data` as strict JSON text (indent 2): non-finite numbers become null.

    Parameters
    ----------
    data : object
        Dicts, lists, numbers, strings, numpy arrays and scalars.

    Returns
    -------
    str
        JSON that every parser accepts (no ``NaN`` or ``Infinity``).
    """
    return json.dumps(finite_or_none(data), indent=2, default=json_default,
                      allow_nan=False)


def target_path(path):
    """The file a write to `path` replaces: the final target of a symbolic link.

    Parameters
    ----------
    path : str or os.PathLike
        An output path.

    Returns
    -------
    str
        The absolute path, symbolic links resolved (:func:`os.path.realpath`).
    """
    return os.path.realpath(os.fspath(path))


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
        path = target_path(path)
        folder = os.path.dirname(path)
        if not os.path.isdir(folder):
            if not self._create:
                raise FileNotFoundError(f"no such folder: {folder!r}")
            os.makedirs(folder)
            self._made.append(folder)
        suffix = os.path.splitext(path)[1]
        fd, tmp = tempfile.mkstemp(prefix='.ncsftc-', suffix=suffix, dir=folder)
        os.close(fd)
        self._staged.append((tmp, path))
        return tmp

    def text(self, path, text):
        """Stage `text` for the file `path`."""
        with open(self._temp(path), 'w', encoding='utf-8') as fh:
            fh.write(text)

    def json(self, path, data):
        """Stage `data` as strict JSON, non-finite numbers as null (serialised first)."""
        if path is not None:
            self.text(path, dumps(data) + '\n')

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
        """Rename every staged file into place (an existing file keeps its mode).

        If a rename fails (or is interrupted), the files not yet renamed
        are removed and the error goes on.
        """
        umask = os.umask(0)
        os.umask(umask)
        try:
            while self._staged:
                tmp, final = self._staged[0]
                try:
                    mode = stat.S_IMODE(os.stat(final).st_mode)
                except FileNotFoundError:
                    mode = 0o666 & ~umask
                os.chmod(tmp, mode)
                os.replace(tmp, final)
                self._staged.pop(0)
        finally:
            self.discard()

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
