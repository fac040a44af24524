# SPDX-License-Identifier: GPL-3.0-or-later
"""The demo's picture gallery (demo/): one exhibit, built through the add-on's operators and
rendered small with Workbench, is not blank (its pixels differ from an empty scene's) and
shows the deformation (the deformed half changes with the frame, the original half does
not); the contact-sheet composer puts each picture where it belongs; the GIF writer's
frames read back as written."""

import os
import tempfile
import unittest

import bpy
import numpy as np

from demo import exhibits, gallery, gif, kit
from tests.blender.support import captured_stderr, reset_scene

SIZE = (160, 100)


class TestExhibitPicture(unittest.TestCase):

    def setUp(self):
        self.scene = reset_scene()
        gallery.setup_render(self.scene, SIZE)
        self.tmp = tempfile.TemporaryDirectory(prefix="morph-gallery-test-")
        cameras = kit.new_collection("Cameras")
        self.built = exhibits.build(exhibits.BY_KEY["taper"], (0.0, 0.0, 0.0), cameras)

    def tearDown(self):
        gallery.remove_picture_scenes([self.built])
        self.tmp.cleanup()

    def path(self, name):
        return os.path.join(self.tmp.name, name)

    def empty_picture(self):
        """The same camera and settings over a scene with nothing in it."""
        empty = bpy.data.scenes.new("Empty picture")
        try:
            empty.collection.objects.link(self.built.camera)
            gallery.setup_render(empty, SIZE)
            empty.world = self.scene.world
            empty.camera = self.built.camera
            return gallery.render(empty, self.path("empty.png"), SIZE)
        finally:
            bpy.data.scenes.remove(empty)

    def test_the_exhibit_renders_and_is_not_blank(self):
        picture = gallery.render_exhibit(self.built, self.path("taper.png"), SIZE)
        self.assertTrue(os.path.isfile(self.path("taper.png")))
        self.assertEqual(picture.shape, (SIZE[1], SIZE[0], 4))
        blank = self.empty_picture()
        # The empty scene is the background alone: one flat colour, light.
        spread = lambda im: float(im[..., :3].std(axis=(0, 1)).max())   # noqa: E731
        self.assertLess(spread(blank), 0.005)
        self.assertGreater(float(blank[..., :3].mean()), 0.6)
        # The exhibit: a large share of pixels off that background, other statistics.
        off = np.abs(picture[..., :3] - blank[..., :3]).max(axis=2) > 0.05
        self.assertGreater(float(off.mean()), 0.08)
        self.assertGreater(spread(picture), spread(blank) + 0.05)
        mean, std, share = gallery.stats(picture)
        self.assertGreater(share, 0.08)
        self.assertNotAlmostEqual(mean, gallery.stats(blank)[0], delta=0.02)

    def test_the_picture_follows_the_animation(self):
        # Frame 1: End Scale 1 (a cylinder beside the original); the still frame: 0 (a cone).
        start = gallery.render_exhibit(self.built, self.path("a.png"), SIZE,
                                       frame=kit.FRAMES[0])
        still = gallery.render_exhibit(self.built, self.path("b.png"), SIZE)
        half = SIZE[0] // 2
        left = np.abs(start[:, :half, :3] - still[:, :half, :3]).max(axis=2) > 0.05
        right = np.abs(start[:, half:, :3] - still[:, half:, :3]).max(axis=2) > 0.05
        self.assertLess(float(left.mean()), 0.01, "the original does not move")
        self.assertGreater(float(right.mean()), 0.05, "the tapered copy does")


class TestJiggleStrip(unittest.TestCase):
    """The jiggle exhibit's still is a strip of frames (a still cannot show a wobble):
    snapshots of the simulated column at several frames, with a camera of their own."""

    @classmethod
    def setUpClass(cls):
        scene = reset_scene()
        # The demo's frame range (kit.empty_scene): the simulation covers the scene's range.
        scene.frame_start, scene.frame_end = kit.FRAMES[0], kit.FRAMES[1] - 1
        cameras = kit.new_collection("Cameras")
        cls.built = exhibits.build(exhibits.BY_KEY["ffd_jiggle"], (0.0, 0.0, 0.0), cameras)

    @classmethod
    def tearDownClass(cls):
        gallery.remove_picture_scenes([cls.built])

    def snapshots(self):
        strip = self.built.collection.children["Jiggle frames"]
        return sorted((o for o in strip.objects if o.name.startswith("Jelly at frame")),
                      key=lambda o: o.location.x)

    def test_the_strip_shows_different_frames(self):
        snaps = self.snapshots()
        self.assertGreaterEqual(len(snaps), 3)
        # The top of each snapshot, relative to its own bottom: the lean differs per frame
        # (the wobble), and the first one (before the jump) stands upright.
        leans = []
        for snap in snaps:
            co = kit.vertices(snap)
            top = co[co[:, 2] > co[:, 2].max() - 1e-3]
            bottom = co[co[:, 2] < co[:, 2].min() + 1e-3]
            leans.append(float(top[:, 0].mean() - bottom[:, 0].mean()))
        self.assertAlmostEqual(leans[0], 0.0, delta=0.02)
        self.assertGreater(max(leans) - min(leans), 0.2, leans)
        self.assertGreater(len({round(v, 2) for v in leans}), 2, leans)

    def test_the_still_is_taken_by_the_strip_camera(self):
        self.assertIsNotNone(self.built.still_camera)
        self.assertIsNot(self.built.still_camera, self.built.camera)
        with tempfile.TemporaryDirectory(prefix="morph-gallery-test-") as tmp:
            still = gallery.render_exhibit(self.built, os.path.join(tmp, "a.png"), SIZE)
            live = gallery.render_exhibit(self.built, os.path.join(tmp, "b.png"), SIZE,
                                          frame=self.built.exhibit.still)
        self.assertEqual(gallery.picture_scene(self.built).camera, self.built.camera)
        differ = np.abs(still[..., :3] - live[..., :3]).max(axis=2) > 0.05
        self.assertGreater(float(differ.mean()), 0.05)


class TestQuietAndTidy(unittest.TestCase):

    def test_quiet_keeps_routine_lines_off_the_console_and_shows_the_rest(self):
        with captured_stderr() as cap:
            with gallery.quiet():
                os.write(1, b"00:01.234  render           | Saved: '/tmp/x/tile.png'\n")
                os.write(1, b"Video append frame 7\n")
                os.write(2, b"WARNING something real\n")
        self.assertIn("WARNING something real", cap.text)
        self.assertNotIn("Saved:", cap.text)
        self.assertNotIn("Video append", cap.text)

    def test_tidy_png_keeps_the_pixels_and_drops_the_metadata(self):
        rng = np.random.default_rng(3)
        image = rng.integers(0, 256, (6, 9, 3)).astype(np.float32) / 255.0
        with tempfile.TemporaryDirectory(prefix="morph-tidy-test-") as tmp:
            paths = [gallery.write_png(os.path.join(tmp, f"{n}.png"), image) for n in (1, 2)]
            before = open(paths[0], "rb").read()
            for path in paths:
                gallery.tidy_png(path)
            after = [open(p, "rb").read() for p in paths]
            back = gallery.read_png(paths[0])
        self.assertEqual(after[0], after[1])
        self.assertLessEqual(len(after[0]), len(before))
        kinds, i = [], 8
        while i < len(after[0]):
            n = int.from_bytes(after[0][i:i + 4], "big")
            kinds.append(after[0][i + 4:i + 8])
            i += 12 + n
        self.assertTrue(set(kinds) <= set(gallery.PNG_KEPT), kinds)
        self.assertEqual(kinds[0], b"IHDR")
        self.assertEqual(kinds[-1], b"IEND")
        np.testing.assert_allclose(back[..., :3], image, atol=0.5 / 255)


class TestContactSheet(unittest.TestCase):

    def test_compose_puts_each_image_in_its_cell(self):
        a = np.zeros((3, 4, 3), np.float32)
        a[...] = (1.0, 0.0, 0.0)
        b = np.zeros((3, 4, 4), np.float32)
        b[...] = (0.0, 0.0, 1.0, 1.0)
        sheet = gallery.compose([a, b], columns=2, gap=1, background=(1.0, 1.0, 1.0))
        self.assertEqual(sheet.shape, (3 + 2, 2 * 4 + 3, 3))
        np.testing.assert_array_equal(sheet[1:4, 1:5], a)
        np.testing.assert_array_equal(sheet[1:4, 6:10], b[..., :3])
        np.testing.assert_array_equal(sheet[0], 1.0)            # the gaps: background
        np.testing.assert_array_equal(sheet[:, 5], 1.0)
        one_column = gallery.compose([a, b], columns=1, gap=0)
        self.assertEqual(one_column.shape, (6, 4, 3))
        np.testing.assert_array_equal(one_column[3:], b[..., :3])
        with self.assertRaises(ValueError):
            gallery.compose([a, np.zeros((2, 4, 3))], columns=2)

    def test_contact_sheet_of_two_png_files(self):
        with tempfile.TemporaryDirectory(prefix="morph-sheet-test-") as tmp:
            colours = [(51 / 255, 102 / 255, 153 / 255), (204 / 255, 0.0, 1.0)]
            paths = []
            for n, colour in enumerate(colours):
                image = np.zeros((4, 6, 3), np.float32)
                image[...] = colour
                image[0, 0] = (0.0, 0.0, 0.0)               # a marker: the top-left pixel
                paths.append(gallery.write_png(os.path.join(tmp, f"{n}.png"), image))
            out = gallery.contact_sheet(paths, os.path.join(tmp, "sheet.png"), columns=2,
                                        factor=1, gap=2)
            sheet = gallery.read_png(out)
        self.assertEqual(sheet.shape[:2], (4 + 4, 2 * 6 + 6))
        for n, colour in enumerate(colours):
            x = 2 + n * 8
            np.testing.assert_allclose(sheet[3, x + 3, :3], colour, atol=1 / 255)
            np.testing.assert_allclose(sheet[2, x, :3], (0.0, 0.0, 0.0), atol=1 / 255,
                                       err_msg="the top row of each picture comes first")
        np.testing.assert_allclose(sheet[0, 0, :3], (1.0, 1.0, 1.0), atol=1 / 255)

    def test_downscale_averages_blocks(self):
        image = np.arange(4 * 4 * 3, dtype=np.float64).reshape(4, 4, 3)
        small = gallery.downscale(image, 2)
        self.assertEqual(small.shape, (2, 2, 3))
        np.testing.assert_allclose(small[0, 0], image[:2, :2].mean(axis=(0, 1)))


class TestGif(unittest.TestCase):

    def test_frames_read_back_as_written(self):
        rng = np.random.default_rng(7)
        colours = (rng.integers(0, 256, (30, 3)) & 0xF8 | 4).astype(np.uint8)
        base = colours[rng.integers(0, 30, (40, 64))]
        frames = [base]
        for i in range(4):
            f = frames[-1].copy()
            f[5 + i * 6:12 + i * 6, 10:30] = colours[rng.integers(0, 30, (7, 20))]
            frames.append(f)
        frames.append(frames[-1].copy())                     # a frame with no change
        data = gif.encode(frames, delay_cs=5)
        self.assertEqual(data[:6], b"GIF89a")
        back = gif.decode(data)
        self.assertEqual(len(back), len(frames))
        for want, got in zip(frames, back):
            np.testing.assert_array_equal(got, want)

    def test_many_colours_and_a_full_code_table(self):
        rng = np.random.default_rng(8)
        noise = rng.integers(0, 256, (120, 160, 3)).astype(np.uint8)
        back = gif.decode(gif.encode([noise]))[0]
        # More than 255 colours: quantised, but close (median cut on 5-bit bins).
        self.assertLess(float(np.abs(back.astype(int) - noise).mean()), 40.0)
        smooth = np.zeros((60, 256, 3), np.uint8)
        smooth[..., 0] = np.arange(256)[None]
        self.assertLessEqual(int(np.abs(gif.decode(gif.encode([smooth]))[0].astype(int)
                                        - smooth).max()), 4)


if __name__ == "__main__":
    unittest.main()
