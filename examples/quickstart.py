"""A tour of the Python API: train on gymnasium's CartPole, imagine, plan, save.

python examples/quickstart.py
"""

import numpy as np
from sapsom_rs import Goal, SapSom
from sapsom_rs.agent import SapSomAgent

# The paper's schedule, shortened: pretraining unfolds the map, then joint learning.
agent = SapSomAgent(seed=0, progress=False).pretrain(300).learn(1500)
model: SapSom = agent.model
print(model)

# A virtual episode: what the model expects after 8 left pushes.
obs = agent.env.reset(seed=123)
imagined = agent.imagine(obs, [0] * 8)
print("imagined theta after 8 left pushes:", np.round(imagined[:, 2], 3))

# One-shot imitation: balance the pole.
goal = Goal([0, 0, 0, 0], [0, 0, 1, 1])
episodes = agent.control(goal, seeds=range(20))
steps = [e.steps for e in episodes]
print(f"balanced {np.mean(steps):.0f} steps on average, {np.mean(np.equal(steps, 200)):.0%} to 200")

model.save("quickstart.safetensors")
assert SapSom.load("quickstart.safetensors").act(obs, goal) == model.act(obs, goal)
