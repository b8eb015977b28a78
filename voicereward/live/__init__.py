"""Train by talking: a live DQN session in the browser, fed by a person's microphone.

:mod:`~.session` steps the paper's DQN and waits for feedback; :mod:`~.waiting` is the one
pause/hold/skip wait that it and :mod:`~.feedback_source` (a person as the feedback of any
gymnasium loop, through :class:`~voicereward.rl.wrappers.VoiceFeedbackWrapper`) share;
:mod:`~.record` keeps the session folder; :mod:`~.server` serves the page, guarded by
:mod:`~.access` (``voicereward live``).
"""
