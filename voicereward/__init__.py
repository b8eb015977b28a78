"""voicereward: spoken feedback -> a reward in [-1, 1], offline.

Modules, one per concept:

- :mod:`voicereward.corpora`   lexicons, the classroom-English list, the 100-phrase dataset
- :mod:`voicereward.audio`     loading, validating, resampling and noising audio
- :mod:`voicereward.tts`       synthesized voices (espeak-ng)
- :mod:`voicereward.asr`       local speech recognition engines (whisper, vosk, pocketsphinx)
- :mod:`voicereward.sentiment` text -> score in [-1, 1]
- :mod:`voicereward.reward`    audio -> feedback value (``to_reward``)
- :mod:`voicereward.evaluation` recognition rates on the dataset (``voicereward eval``)
- :mod:`voicereward.images`    rendered (or real) table images, one class per state
- :mod:`voicereward.env`       the table-balancing gymnasium environment
- :mod:`voicereward.dqn`       the paper's DQN trainer
- :mod:`voicereward.feedback`  feedback schedules and simulated trainers
- :mod:`voicereward.ensemble`  many seeds trained at once, equal to one by one
- :mod:`voicereward.experiments` the paper's 30-run grid, resumable
- :mod:`voicereward.live`      the live browser trainer
- :mod:`voicereward.cli`       the ``voicereward`` command
"""

__version__ = "0.1.0"
