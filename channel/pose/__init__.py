"""Receivers with an unknown pose or pointing direction (Shen et al. 2020; Zhou et al. 2018):
the RSS models, their Jacobians and their Cramér-Rao bounds."""
