deal_ii_pickup_tests()
sable_label_tests(fast)
