# Tolerances of the project's golden-bag tests (tests/system/test_golden_bags.py): the shipped
# defaults, and a change for the better fails too, since any change of the closed loop means
# the golden bags are out of date (`make golden` writes them again and prints what changed).
version: 1
extends: default
improvement: fail
