"""The synthetic catalogues, as data: the demo's six objects, the benchmark's 25 APC 2015
products and its two lighting regimes ("lab" and "venue")."""

from __future__ import annotations

from .scene import Lighting, SyntheticObject

DEMO_CATALOGUE = (
    SyntheticObject(
        "red_cereal_box", "box", (0.06, 0.12, 0.16), (200, 35, 30), (245, 235, 220), "stripes"
    ),
    SyntheticObject(
        "blue_can", "cylinder", (0.07, 0.07, 0.11), (30, 70, 190), (220, 220, 230), "stripes"
    ),
    SyntheticObject(
        "green_book", "box", (0.12, 0.03, 0.19), (40, 150, 60), (240, 220, 40), "checker"
    ),
    SyntheticObject("white_cards", "box", (0.10, 0.08, 0.03), (235, 235, 230)),
    SyntheticObject("black_cup", "cylinder", (0.08, 0.08, 0.10), (25, 25, 28), no_depth=True),
    SyntheticObject(
        "orange_duck", "box", (0.07, 0.06, 0.07), (240, 130, 20), (250, 200, 60), "checker"
    ),
)

# the benchmark: products of the Amazon Picking Challenge 2015, as the paper used
Object = SyntheticObject
RED, WHITE, YELLOW, BLACK = (195, 30, 28), (240, 238, 232), (238, 198, 30), (30, 30, 32)
CATALOGUE = (
    Object("oreo_mega_stuf", "box", (0.07, 0.20, 0.09), (25, 60, 160), WHITE, "text", shine=0.3),
    Object("cheezit_big_original", "box", (0.06, 0.15, 0.20), RED, (245, 232, 210), "band"),
    Object("genuine_joe_plastic_stir_sticks", "box", (0.09, 0.13, 0.10), WHITE, RED, "band"),
    Object(
        "champion_copper_plus_spark_plug",
        "box",
        (0.025, 0.09, 0.15),
        (205, 40, 35),
        WHITE,
        "text",
        shine=0.8,
    ),
    Object("crayola_64_ct", "box", (0.05, 0.14, 0.12), YELLOW, (40, 140, 60), "stripes"),
    Object(
        "highland_6539_self_stick_notes",
        "box",
        (0.076, 0.076, 0.025),
        (245, 225, 70),
        parts=((0.0, -0.05), (0.0, 0.05)),
    ),
    Object(
        "munchkin_white_hot_duck_bath_toy",
        "ellipsoid",
        (0.09, 0.07, 0.07),
        (242, 205, 40),
        shine=0.7,
    ),
    Object("kong_duck_dog_toy", "ellipsoid", (0.12, 0.08, 0.08), (228, 188, 45), deform=0.2),
    Object("kong_sitting_frog_dog_toy", "ellipsoid", (0.10, 0.09, 0.10), (80, 165, 50), deform=0.2),
    Object(
        "feline_greenies_dental_treats",
        "ellipsoid",
        (0.05, 0.15, 0.19),
        (40, 120, 60),
        (240, 210, 60),
        "text",
        no_depth=True,
        shine=0.6,
        deform=0.12,
    ),
    Object(
        "kong_air_dog_squeakair_tennis_ball",
        "ellipsoid",
        (0.063, 0.063, 0.063),
        (195, 215, 55),
        parts=((0.0, -0.075), (0.0, 0.0), (0.0, 0.075)),
    ),
    Object(
        "kyjen_squeakin_eggs_plush_puppies",
        "ellipsoid",
        (0.06, 0.05, 0.05),
        (120, 170, 220),
        WHITE,
        "checker",
        parts=((-0.04, -0.055), (0.03, 0.0), (-0.03, 0.06)),
        deform=0.15,
    ),
    Object(
        "first_years_take_and_toss_straw_cup",
        "cylinder",
        (0.075, 0.075, 0.10),
        (50, 170, 210),
        WHITE,
        "stripes",
        shine=0.6,
        parts=((0.0, -0.045), (0.0, 0.045)),
    ),
    Object(
        "paper_mate_12_count_mirado_black_warrior",
        "box",
        (0.19, 0.012, 0.012),
        BLACK,
        (200, 165, 60),
        "text",
        parts=((0, -0.03), (0, -0.01), (0, 0.01), (0, 0.03)),
    ),
    Object(
        "rolodex_jumbo_pencil_cup",
        "cylinder",
        (0.09, 0.09, 0.14),
        (28, 28, 30),
        no_depth=True,
        shine=0.3,
        opacity=0.8,
    ),
    Object("expo_dry_erase_board_eraser", "box", (0.13, 0.05, 0.035), BLACK, (30, 80, 170), "band"),
    Object(
        "stanley_66_052",
        "box",
        (0.025, 0.10, 0.20),
        YELLOW,
        BLACK,
        "band",
        shine=0.8,
    ),
    Object("mead_index_cards", "box", (0.13, 0.08, 0.02), (244, 244, 240)),
    Object(
        "mark_twain_huckleberry_finn",
        "box",
        (0.11, 0.18, 0.025),
        (235, 228, 205),
        (60, 60, 80),
        "text",
    ),
    Object(
        "laugh_out_loud_joke_book", "box", (0.13, 0.19, 0.012), WHITE, (230, 120, 30), "checker"
    ),
    Object(
        "elmers_washable_no_run_school_glue",
        "cylinder",
        (0.05, 0.05, 0.15),
        WHITE,
        (235, 120, 20),
        "band",
        shine=0.8,
    ),
    Object(
        "safety_works_safety_glasses",
        "box",
        (0.05, 0.17, 0.10),
        (200, 215, 230),
        BLACK,
        "band",
        no_depth=True,
        shine=1.0,
        opacity=0.3,
    ),
    Object(
        "mommys_helper_outlet_plugs",
        "box",
        (0.025, 0.10, 0.15),
        (235, 235, 240),
        (40, 90, 180),
        "text",
        no_depth=True,
        shine=1.0,
        opacity=0.5,
    ),
    Object(
        "dr_browns_bottle_brush",
        "cylinder",
        (0.06, 0.06, 0.20),
        (150, 190, 230),
        WHITE,
        "band",
        no_depth=True,
        shine=1.0,
        opacity=0.4,
    ),
    Object(
        "sharpie_accent_tank_style_highlighters",
        "box",
        (0.02, 0.12, 0.17),
        (230, 80, 160),
        (245, 230, 50),
        "stripes",
        shine=0.9,
    ),
)

# the benchmark's lighting regimes, before each frame's jitter
LIGHTING = {
    "lab": Lighting(direction=(-0.45, 0.3, 0.84), ambient=0.5, key=0.55, specular=0.25, noise=4.0),
    "venue": Lighting(
        direction=(-0.7, 0.15, 0.7),
        ambient=0.06,
        key=1.5,
        specular=1.0,
        gain=1.4,
        tint=(1.0, 0.88, 0.7),
        noise=6.0,
        shadows=True,
        washout=0.8,
    ),
}
