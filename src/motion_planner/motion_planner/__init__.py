"""Motion planner of Levine (2009), chapter 7."""
