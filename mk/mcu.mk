# Rules of the microcontroller work (issue 6): the scrolling window's host test.

# ---- hooks into make test ----------------------------------------------

$(BUILD)/test_window: tests/c/test_window.c $(BUILD)/libsonarmap.a
	$(CC) $(CPPFLAGS) $(WARN_TEST) $(CFLAGS) $< $(BUILD)/libsonarmap.a -lm -o $@

C_TESTS += $(BUILD)/test_window
test-c: $(BUILD)/test_window
