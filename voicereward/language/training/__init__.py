"""Training the language side: the encoder head (:mod:`~.head`), the distilled student
(:mod:`~.student`), the llm backend's prompts (:mod:`~.prompts`) and the utterance generator
(:mod:`~.utterances`). Inference code never imports this package."""
