"""How many labelled images the DQN's CNN needs: the ceiling of learning from N feedbacks.

A feedback says at most which action is right for one image; so a learner taught by N
feedbacks can do no better than the same CNN trained as a plain classifier on N images whose
state is known. This trains it so (cross-entropy, Adam, batches of 32) on N random training
images and prints each state's held-out accuracy.

    python eval/teach_supervised_bound.py NUISANCE N STEPS LEARNING_RATE
    python eval/teach_supervised_bound.py 0.2 150 1500 0.001

Measured 2026-12-18 (seed 0): nuisance 0.2: 30 images 43-99% per state, 150 images 94-100%
(the paper's 95% on every state only just); nuisance 0.1: 100 images 90-100%; nuisance 0
(clean): 30 images 100% on every state.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from voicereward.rl.dqn import QNetwork
from voicereward.rl.env import ImageConfig, load_images


def main() -> None:
    nuisance, n, steps, lr = (
        float(sys.argv[1]),
        int(sys.argv[2]),
        int(sys.argv[3]),
        float(sys.argv[4]),
    )
    images = load_images(ImageConfig(nuisance=nuisance))
    torch.manual_seed(0)
    net = QNetwork()
    x = net.preprocess(torch.from_numpy(np.array(images.train.images)))
    y = torch.from_numpy(np.array(images.train.labels)).long()
    x_test = net.preprocess(torch.from_numpy(np.array(images.test.images)))
    y_test = torch.from_numpy(np.array(images.test.labels))
    rng = np.random.default_rng(0)
    chosen = rng.choice(len(x), n, replace=False)
    optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    for step in range(steps):
        batch = torch.from_numpy(rng.choice(chosen, min(32, n)))
        loss = torch.nn.functional.cross_entropy(net.q_values(x[batch]), y[batch])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if (step + 1) % max(1, steps // 5) == 0:
            with torch.no_grad():
                predicted = net.q_values(x_test).argmax(1)
            per_state = [float((predicted[y_test == k] == k).float().mean()) for k in range(5)]
            print(step + 1, [round(a, 2) for a in per_state])


if __name__ == "__main__":
    main()
