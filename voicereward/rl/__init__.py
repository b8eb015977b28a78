"""The learner's side: rendered table images (:mod:`~.images`), the gymnasium environment
(:mod:`~.env`), the paper's DQN (:mod:`~.dqn`, Algorithm 1 read top to bottom), the one-step
TD target and loss written once (:mod:`~.td`), the one greedy evaluation per state
(:mod:`~.evaluation`), many seeds at once (:mod:`~.ensemble`, with :mod:`~.fused_adadelta`),
feedback schedules and simulated trainers (:mod:`~.feedback`) and the wrapper that brings
voice feedback to any gymnasium loop (:mod:`~.wrappers`)."""
