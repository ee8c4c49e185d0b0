"""The ten EvoGym-style tasks: each as a :class:`TaskBatch` of K worlds (``TASK_CLASSES``) and as a gymnasium env,
a batch of one, registered on import as ``pgde/<Task>-v0`` (``ENV_CLASSES``).

    import gymnasium, pgde_evaluator.tasks
    env = gymnasium.make('pgde/Walker-v0', body=np.array(...), render_mode=None)
    batch = pgde_evaluator.tasks.TASK_CLASSES['Walker-v0'](body, n_worlds=16)
"""

import gymnasium

from .base import TaskBatch, VoxelEnv
from .locomotion import (BidirectionalWalker, BridgeWalker, DownStepper, GapJumper, ObstacleTraverser,
                         PlatformJumper, UpStepper, Walker)
from .manipulation import BeamSlider, Pusher

TASK_CLASSES = {cls.task: cls for cls in (Walker, BridgeWalker, Pusher, DownStepper, BidirectionalWalker,
                                          UpStepper, ObstacleTraverser, BeamSlider, PlatformJumper, GapJumper)}
TASKS = list(TASK_CLASSES)                         # 'Walker-v0', ... (EvoGym's names)
TASK_IDS = [f'pgde/{t}' for t in TASKS]            # gymnasium ids

# one gymnasium env class per task (WalkerEnv, ...), module attributes so that gymnasium finds them by name
ENV_CLASSES = {}
for _task, _cls in TASK_CLASSES.items():
    _name = f'{_cls.__name__}Env'
    ENV_CLASSES[_task] = globals()[_name] = type(_name, (VoxelEnv,), {'task_class': _cls, '__module__': __name__})
    if f'pgde/{_task}' not in gymnasium.registry:
        gymnasium.register(id=f'pgde/{_task}', entry_point=f'{__name__}:{_name}', max_episode_steps=_cls.max_steps)


def task_class(task: str) -> type:
    """The TaskBatch class of ``task``, named as EvoGym names it or by its gymnasium id."""
    name = task.removeprefix('pgde/')
    if name not in TASK_CLASSES:
        raise ValueError(f'unknown task {task!r}; known tasks: {", ".join(TASK_IDS)}')
    return TASK_CLASSES[name]


__all__ = ['ENV_CLASSES', 'TASK_CLASSES', 'TASKS', 'TASK_IDS', 'TaskBatch', 'VoxelEnv', 'task_class', 'BeamSlider',
           'BidirectionalWalker', 'BridgeWalker', 'DownStepper', 'GapJumper', 'ObstacleTraverser', 'PlatformJumper',
           'Pusher', 'UpStepper', 'Walker']
