"""Train by talking: a live DQN session in the browser, fed by a person's microphone.

:mod:`voicereward.live.session` steps the paper's DQN and waits for feedback,
:mod:`voicereward.live.record` keeps the session folder, :mod:`voicereward.live.server` serves
the page (``voicereward live``).
"""
