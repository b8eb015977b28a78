"""The learner's side: rendered table images (:mod:`~.images`), the gymnasium environment
(:mod:`~.env`), the paper's DQN (:mod:`~.dqn`), many seeds at once (:mod:`~.ensemble`),
feedback schedules and simulated trainers (:mod:`~.feedback`) and the wrapper that brings
voice feedback to any gymnasium loop (:mod:`~.wrappers`)."""
