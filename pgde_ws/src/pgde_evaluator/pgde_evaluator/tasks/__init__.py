"""The ten EvoGym-style tasks as gymnasium envs, registered on import as ``pgde/<Task>-v0``.

    import gymnasium, pgde_evaluator.tasks
    env = gymnasium.make('pgde/Walker-v0', body=np.array(...), render_mode=None)
"""

import gymnasium

from .base import VoxelEnv
from .locomotion import (BidirectionalWalker, BridgeWalker, DownStepper, GapJumper, ObstacleTraverser,
                         PlatformJumper, UpStepper, Walker)
from .manipulation import BeamSlider, Pusher

ENV_CLASSES = {cls.task: cls for cls in (Walker, BridgeWalker, Pusher, DownStepper, BidirectionalWalker,
                                         UpStepper, ObstacleTraverser, BeamSlider, PlatformJumper, GapJumper)}
TASKS = list(ENV_CLASSES)                          # 'Walker-v0', ... (EvoGym's names)
TASK_IDS = [f'pgde/{t}' for t in TASKS]            # gymnasium ids

for _task, _cls in ENV_CLASSES.items():
    if f'pgde/{_task}' not in gymnasium.registry:
        gymnasium.register(id=f'pgde/{_task}', entry_point=f'{_cls.__module__}:{_cls.__name__}',
                           max_episode_steps=_cls.max_steps)

__all__ = ['ENV_CLASSES', 'TASKS', 'TASK_IDS', 'VoxelEnv', 'BeamSlider', 'BidirectionalWalker', 'BridgeWalker',
           'DownStepper', 'GapJumper', 'ObstacleTraverser', 'PlatformJumper', 'Pusher', 'UpStepper', 'Walker']
