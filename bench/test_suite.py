"""Tests of the suite's marker replacement: python3 -m unittest bench/test_suite.py"""
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from suite_md import MarkerError, replace_block, replace_blocks, table  # noqa: E402

DOC = """# Benchmarks

Prose before.

## One

Hand-written text of one.
<!-- suite:a -->
old table a
<!-- /suite:a -->
More prose after a, kept.

## Two

Text of two.

### Two point one

Deeper.

## Three
Last words.
"""


class ReplaceBlock(unittest.TestCase):
    def test_replaces_only_between_markers(self):
        out = replace_block(DOC, "a", "| new |\n|---|", "## One")
        self.assertIn("<!-- suite:a -->\n| new |\n|---|\n<!-- /suite:a -->\n", out)
        self.assertNotIn("old table a", out)
        # Everything outside the block is byte for byte the same.
        before, after = DOC.split("<!-- suite:a -->")[0], DOC.split("<!-- /suite:a -->")[1]
        self.assertTrue(out.startswith(before + "<!-- suite:a -->"))
        self.assertTrue(out.endswith("<!-- /suite:a -->" + after))

    def test_idempotent(self):
        once = replace_block(DOC, "a", "x\ny", "## One")
        self.assertEqual(replace_block(once, "a", "x\ny", "## One"), once)
        new = replace_block(DOC, "b", "z", "## Two")
        self.assertEqual(replace_block(new, "b", "z", "## Two"), new)

    def test_missing_block_goes_to_the_end_of_its_section(self):
        out = replace_block(DOC, "b", "table b", "## Two")
        # After the subsection (same section), before "## Three", blank lines around it.
        self.assertIn("Deeper.\n\n<!-- suite:b -->\ntable b\n<!-- /suite:b -->\n\n## Three\n", out)
        self.assertEqual(out.replace("\n<!-- suite:b -->\ntable b\n<!-- /suite:b -->\n", ""), DOC)

    def test_missing_block_in_a_subsection_stops_at_the_next_heading(self):
        out = replace_block(DOC, "c", "c!", "### Two point one")
        self.assertIn("Deeper.\n\n<!-- suite:c -->\nc!\n<!-- /suite:c -->\n\n## Three", out)

    def test_missing_block_in_the_last_section(self):
        out = replace_block(DOC, "d", "d!", "## Three")
        self.assertTrue(out.endswith("Last words.\n\n<!-- suite:d -->\nd!\n<!-- /suite:d -->\n"), out)

    def test_missing_section_is_created_at_the_end(self):
        out = replace_block(DOC, "e", "e!", "## Gallery")
        self.assertTrue(out.startswith(DOC.rstrip("\n")))
        self.assertTrue(out.endswith("Last words.\n\n## Gallery\n\n<!-- suite:e -->\ne!\n<!-- /suite:e -->\n"), out)

    def test_headings_must_match_exactly(self):
        # "## Two point one" is not "## Two" and a "###" is not a "##".
        out = replace_block(DOC, "f", "f!", "## Two point one")
        self.assertTrue(out.endswith("## Two point one\n\n<!-- suite:f -->\nf!\n<!-- /suite:f -->\n"))

    def test_unbalanced_or_duplicated_markers_are_errors(self):
        with self.assertRaises(MarkerError):
            replace_block(DOC.replace("<!-- /suite:a -->\n", ""), "a", "x", "## One")
        with self.assertRaises(MarkerError):
            replace_block(DOC.replace("<!-- suite:a -->\n", ""), "a", "x", "## One")
        with self.assertRaises(MarkerError):
            replace_block(DOC + "<!-- suite:a -->\n<!-- /suite:a -->\n", "a", "x", "## One")
        swapped = DOC.replace("<!-- suite:a -->", "@@").replace("<!-- /suite:a -->", "<!-- suite:a -->")
        with self.assertRaises(MarkerError):
            replace_block(swapped.replace("@@", "<!-- /suite:a -->"), "a", "x", "## One")
        with self.assertRaises(MarkerError):
            replace_block(DOC, "bad name", "x", "## One")

    def test_other_blocks_are_untouched(self):
        doc = replace_block(DOC, "b", "b1", "## Two")
        out = replace_blocks(doc, [("a", "a2", "## One")])
        self.assertIn("<!-- suite:b -->\nb1\n<!-- /suite:b -->", out)
        self.assertIn("<!-- suite:a -->\na2\n<!-- /suite:a -->", out)

    def test_empty_content(self):
        out = replace_block(DOC, "a", "", "## One")
        self.assertIn("<!-- suite:a -->\n<!-- /suite:a -->", out)


class Table(unittest.TestCase):
    def test_table(self):
        self.assertEqual(table(["a", "b"], [[1, None]]), "| a | b |\n|---|---|\n| 1 | — |")


if __name__ == "__main__":
    unittest.main()
