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


def _row(scene, key, label=None):
    return {"key": key, "label": label or key, "scene": {"name": scene, "label": scene.upper(), "data": f"x/{scene}.nii",
                                                        "dims": [4, 5, 6], "type": "u8", "size": [8, 8], "step": 0.5,
                                                        "tf": "auto", "camera": {"azimuth": 30, "elevation": 20}},
            "precompute_ms": 1500.0, "frame_min_ms": 20.0, "frame_median_ms": 30.0, "peak_rss_mib": 12.4, "cmd": "c"}


class Report(unittest.TestCase):
    def test_gallery_items_cover_every_scene_of_a_group(self):
        import suite_report as R
        keys = R.GALLERY_KEYS["data"]
        rows = [_row(sc, k) for sc in ("a", "b") for k in keys + ["phong"]]
        res = {"groups": {"data": {"rows": rows},
                          "head": {"scene": "H", "rows": [_row("h", "phong")], "references": {"ambient": {"spp": 4}}}}}
        got = [(name, label, k) for name, label, k, _ in R.gallery_items(res)]
        self.assertEqual(got, [("h", "H", "phong"), ("h", "H", "ref:ambient")]
                         + [(sc, sc.upper(), k) for sc in ("a", "b") for k in keys])

    def test_data_block_names_each_volume_once(self):
        import suite_report as R
        out = R.data_block({"rows": [_row("a", "phong"), _row("a", "lao"), _row("b", "phong")]})
        self.assertEqual(out.count("| A | `x/a.nii` | 4×5×6 u8 | phong |"), 1)
        self.assertIn("|  |  |  | lao | 1.50 s | 20 ms / 30 ms | 12 MiB |", out)
        self.assertIn("| B | `x/b.nii` |", out)
        self.assertIn("camera azimuth 30°, elevation 20°", out)


if __name__ == "__main__":
    unittest.main()
