"""Genetic operators on removal sequences (root last): pure functions and thin pymoo classes."""

from dspstudio.core.operators.break_join import BreakJoinMutation, break_join
from dspstudio.core.operators.crossover import OrderCrossover, ox
from dspstudio.core.operators.cut_paste import CutPasteMutation, cut_paste
from dspstudio.core.operators.mutation import ChainedMutation, SwapMutation, swap

__all__ = [
    "BreakJoinMutation",
    "ChainedMutation",
    "CutPasteMutation",
    "OrderCrossover",
    "SwapMutation",
    "break_join",
    "cut_paste",
    "ox",
    "swap",
]
