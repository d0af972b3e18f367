"""Design of experiments: two-level screens, steepest ascent, Box-Behnken, ANOVA, plots."""
