"""Audio in: loading and resampling (:mod:`~voicereward.speech.audio`), voice activity
(:mod:`~voicereward.speech.vad`), noise reduction (:mod:`~voicereward.speech.enhance`),
synthesized voices (:mod:`~voicereward.speech.tts`) and the ASR engines
(:mod:`~voicereward.speech.asr`). Audio in, a transcript out; it knows nothing of sentiment."""
