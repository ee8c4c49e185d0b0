"""The methods, one row each: which sources make the offspring, the rule for p_m, how the
generator is asked, and the title the tables print.  One loop runs them all (loop.py); a new
method is a new row.  No rclpy here.

Offspring of a generation of N: a method with two sources splits N by its ratio (eq. 12), the
first source making N_m, the second N_d; a method with one source has it make all N (its
ratio, if any, is p_m = 1: GA is PGDE without diffusion).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Tuple, Union

from .ratio import AdaptiveRatio, FixedRatio, NoRatio
from .sources import SOURCES

LABEL_MODES = ('soft', 'binary')


@dataclass(frozen=True)
class Method:
    """title:          name in the bench's tables and plots.
    sources:        offspring sources (sources.SOURCES); with a ratio, (N_m's, N_d's).
    ratio:          rule for p_m: AdaptiveRatio (eq. 11), FixedRatio (p_m0 or a given p_m),
                    NoRatio (p_m none).
    label_mode:     preference labels the generator trains on ("soft" eq. 1, "binary" CDMEO).
    use_confidence: conf, confidence-scaled guidance (eq. 8); false gives lambda_t = lambda.
    use_guidance:   whether the generator's samples are guided at all.
    """
    title: str
    description: str
    sources: Tuple[str, ...] = ('mutation', 'diffusion')
    ratio: Union[AdaptiveRatio, FixedRatio, NoRatio] = AdaptiveRatio()
    label_mode: str = 'soft'
    use_confidence: bool = True
    use_guidance: bool = True

    def __post_init__(self):
        unknown = [s for s in self.sources if s not in SOURCES]
        if unknown or not 1 <= len(self.sources) <= 2:
            raise ValueError(f'{self.title}: sources {self.sources}: one or two of {", ".join(SOURCES)}')
        if len(self.sources) == 2 and isinstance(self.ratio, NoRatio):
            raise ValueError(f'{self.title}: two sources need a ratio to split N into N_m and N_d')
        if len(self.sources) == 1 and not (isinstance(self.ratio, NoRatio) or self.ratio == FixedRatio(1.0)):
            raise ValueError(f'{self.title}: one source makes all N: its ratio is NoRatio() or FixedRatio(1.0)')
        if self.label_mode not in LABEL_MODES:
            raise ValueError(f'{self.title}: label_mode {self.label_mode!r}: one of {", ".join(LABEL_MODES)}')

    @property
    def diffusion(self) -> bool:
        """Whether the method asks the generator for offspring (and so needs one)."""
        return any(SOURCES[s].needs_generator for s in self.sources)

    @property
    def adaptive(self) -> bool:
        """Whether p_m follows eq. 11."""
        return self.ratio.adaptive


METHODS: Dict[str, Method] = {
    'pgde': Method('PGDE', 'PGDE: soft preferences, confidence-scaled guidance, adaptive ratio (eq. 9-12)'),
    'cdmeo': Method('CDMEO', 'CDMEO: binary labels (top fraction = 1), plain guidance, fixed ratio p_m0',
                    ratio=FixedRatio(), label_mode='binary', use_confidence=False),
    'ga': Method('GA', 'GA: mutation only (EvoGym GA mutation), no generator',
                 sources=('mutation',), ratio=FixedRatio(1.0)),
    'random': Method('Random', 'Random search: every offspring a random valid body (EvoGym sampler)',
                     sources=('random',), ratio=NoRatio()),
    'cppn-neat': Method('CPPN-NEAT', 'CPPN-NEAT: NEAT (neat-python) evolves CPPN genomes drawn as bodies (EvoGym '
                        'examples/cppn_neat configuration, NEAT population = offspring_per_generation)',
                        sources=('cppn',), ratio=NoRatio()),
    'pgde-no-conf': Method('PGDE w/o Conf.', 'PGDE without confidence scaling (lambda_t = lambda)',
                           use_confidence=False),
    'pgde-fixed-ratio': Method('PGDE w/o Adaptive Ratio', 'PGDE without the adaptive ratio (p_m fixed at p_m0)',
                               ratio=FixedRatio()),
    'pgde-binary': Method('PGDE w/o Soft Pref.', 'PGDE without soft preferences (binary labels)',
                          label_mode='binary'),
    # CDMEO with one of PGDE's three parts: whether a part helps only together with another one
    # (docs/bench.md, "Making PGDE work", PlatformJumper-v0). Not in the paper's tables.
    'cdmeo-adaptive-ratio': Method('CDMEO + Adaptive Ratio', 'CDMEO with the adaptive ratio (eq. 11)',
                                   label_mode='binary', use_confidence=False),
    'cdmeo-conf': Method('CDMEO + Conf.', 'CDMEO with confidence-scaled guidance (eq. 8)', ratio=FixedRatio(),
                         label_mode='binary'),
    'cdmeo-soft-pref': Method('CDMEO + Soft Pref.', 'CDMEO with soft preferences (eq. 1)', ratio=FixedRatio(),
                              use_confidence=False),
}
