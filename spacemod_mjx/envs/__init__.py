"""Task environments: the pursuit-evasion task as Brax environments over MJX."""
