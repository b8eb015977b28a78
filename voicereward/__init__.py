"""voicereward: spoken feedback -> a reward in [-1, 1], offline.

Modules, one per concept:

- :mod:`voicereward.corpora`   lexicons, the classroom-English list, the 100-phrase dataset
- :mod:`voicereward.audio`     loading, validating, resampling and noising audio
- :mod:`voicereward.tts`       synthesized voices (espeak-ng)
- :mod:`voicereward.asr`       local speech recognition engines (whisper, vosk, pocketsphinx)
- :mod:`voicereward.sentiment` text -> score in [-1, 1]
- :mod:`voicereward.reward`    audio -> feedback value (``to_reward``)
- :mod:`voicereward.env`       the table-balancing gymnasium environment
- :mod:`voicereward.dqn`       the paper's DQN trainer
- :mod:`voicereward.cli`       the ``voicereward`` command
"""

__version__ = "0.1.0"
