"""voicereward: spoken feedback -> a reward in [-1, 1], offline.

The code follows the data, one sub-package per stage; a lower layer never imports a higher
one (``tests/test_layout.py`` checks it):

- :mod:`voicereward.speech`      audio in: loading, VAD, enhancement, TTS voices, ASR engines
- :mod:`voicereward.language`    text in, a sentiment score out (``load_sentiment``)
- :mod:`voicereward.reward`      audio -> feedback (``to_reward``), calibration, ``eval``
- :mod:`voicereward.rl`          environment, images, DQN, ensembles, trainers, wrappers
- :mod:`voicereward.experiments` the paper's grids, the sweep, the feedback-error study
- :mod:`voicereward.live`        the live browser trainer
- :mod:`voicereward.cli`         the ``voicereward`` command

Below them: :mod:`voicereward.corpora` (lexicons, the 100-phrase dataset),
:mod:`voicereward.resources` (shipped files), :mod:`voicereward.text` (the one normaliser),
:mod:`voicereward.files`, :mod:`voicereward.plots`, :mod:`voicereward.errors`. The module
paths of 0.1 (``voicereward.env``, ``voicereward.wrappers``, ...) still import: see
:mod:`voicereward._moved`.
"""

from voicereward import _moved

_moved.install()

__version__ = "0.1.0"
