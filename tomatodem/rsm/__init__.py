"""Response surfaces: second-order fits, solving for a target, desirability."""
