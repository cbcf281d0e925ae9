"""Ill-conditioned hysteresis (chapter sections 6-7, eq. 22-33): when the inverse fails, and the cure.

=========================  ==============================================================
``diagnose``                conditioning of a model: which slopes are non-positive, and why
``SingularityFreePI``       the mapping to a singularity-free domain, its inverse and back
``ExactInverse``            an exact per-sample inverse for any weights (minor loops included)
``chapter_example``, ...    the chapter's teaching constructions (Fig. 16-22)
=========================  ==============================================================

Implementation: ``_conditioning``, ``_singularity_free`` (eq. 22-33), ``_exact_inverse``,
``_teaching_examples``. See docs/mathematics.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from ._conditioning import ZERO_RTOL, Conditioning, classify, diagnose
    from ._exact_inverse import ExactInverse, exact_inverse_reference
    from ._singularity_free import (
        SingularityFreePI,
        map_reference,
        plan_turns,
        play_part,
        singularity_free_from_rest,
        transformed_slopes,
        transformed_weights,
    )
    from ._teaching_examples import (
        Curve,
        Figure,
        all_figures,
        chapter_example,
        fig16_loading_curve,
        fig17_eq13_inverse,
        fig21_z_against_y,
        fig22_inverse_through_mapping,
        loop_excitation,
    )

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "ZERO_RTOL",
    "Conditioning",
    "Curve",
    "ExactInverse",
    "Figure",
    "SingularityFreePI",
    "all_figures",
    "chapter_example",
    "classify",
    "diagnose",
    "exact_inverse_reference",
    "fig16_loading_curve",
    "fig17_eq13_inverse",
    "fig21_z_against_y",
    "fig22_inverse_through_mapping",
    "loop_excitation",
    "map_reference",
    "plan_turns",
    "play_part",
    "singularity_free_from_rest",
    "transformed_slopes",
    "transformed_weights",
]
