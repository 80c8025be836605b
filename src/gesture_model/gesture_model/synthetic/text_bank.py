"""Sentences for the SYNTHETIC co-speech corpus (written for this project; no external text).

Two topics, as in the report's data (section 2.1: the training conversation is about politics, the test
conversation about acting), so the test split never repeats a training sentence. ``BACKCHANNELS`` are the
short replies of the resting / listening state; ``OPENERS`` are prepended at random for variety.
"""

from __future__ import annotations

POLITICS: tuple[str, ...] = (
    "The city council never votes on the budget before the summer break.",
    "I think the real question is who pays for the new bridge.",
    "Every candidate promises lower taxes and nobody explains how.",
    "The election was decided by a few thousand votes in two districts.",
    "Public transport should be cheap enough that people actually use it.",
    "They changed the voting rules three months before the deadline.",
    "My neighbour has been campaigning for a new school for years.",
    "The mayor spoke for an hour and said almost nothing about housing.",
    "People care much more about rents than about foreign policy.",
    "A coalition only works when both parties give something up.",
    "The debate last night was louder than it was useful.",
    "Local newspapers used to keep an eye on the council, and now they are gone.",
    "Half of the parliament was not even there for the final vote.",
    "I would rather have a boring government that fixes the roads.",
    "The new law sounds fair, but the details are a complete mess.",
    "Young voters stay at home because nobody talks to them.",
    "The opposition has no plan, they just say no to everything.",
    "If you raise the minimum wage, small shops will have to adapt.",
    "The referendum split families right down the middle.",
    "Nobody reads the report, they only read the headline about it.",
    "Water prices went up twice this year without any explanation.",
    "The minister resigned, and a week later nobody remembered why.",
    "We need more nurses, not another commission about nurses.",
    "Campaign money decides far more than people like to admit.",
    "The trains are late every single morning, and the fares keep rising.",
    "A good politician listens first and talks second.",
    "The park was sold to a developer behind closed doors.",
    "The polls were wrong again, and by a very wide margin.",
    "My grandmother still votes in every election, rain or shine.",
    "The parties agree on the problem and fight about everything else.",
    "Cutting the library hours saves almost no money at all.",
    "The speech was written for television, not for the people in the room.",
    "They promised cleaner air and then approved the new motorway.",
    "Taxes are the price we pay for roads, schools and hospitals.",
    "The union and the government finally agreed after six weeks.",
    "Every four years the same arguments come back in new clothes.",
    "Housing is the issue that decides this election, nothing else.",
    "The committee meets on Tuesdays, and nobody from the public comes.",
    "It is hard to trust a party that changes its mind every month.",
    "The budget deficit is smaller than last year, but it is still there.",
)

ACTING: tuple[str, ...] = (
    "The best actors listen on stage as much as they speak.",
    "She rehearsed the final scene every evening for a month.",
    "Comedy is much harder to perform than tragedy.",
    "The director asked him to play the villain with a smile.",
    "A small theatre forgives nothing, the audience sees every blink.",
    "He forgot his lines on opening night and improvised for a minute.",
    "Film acting is quiet, the camera is always close to your face.",
    "The costume weighed twenty kilos, and she danced in it anyway.",
    "Auditions are brutal, you get three minutes and a polite thank you.",
    "I loved the play, but the second act was far too long.",
    "Good timing on stage is mostly about the pauses.",
    "The audience laughed at the wrong moment and he kept going.",
    "Every night the performance is a little bit different.",
    "She studied the character's walk before she learned a single line.",
    "The lighting designer made the whole stage look like a winter forest.",
    "Stage fright never really leaves, you just learn to use it.",
    "The young actor stole the show from the famous lead.",
    "A musical needs actors who can sing while they run up the stairs.",
    "He played the same role for six years and still found new details.",
    "Shakespeare is easier once you stop being afraid of the language.",
    "The rehearsal room smelled of coffee and fresh paint.",
    "Improvisation teaches you to accept every idea your partner offers.",
    "The critics hated the film and the audience adored it.",
    "She cried real tears in every single performance.",
    "The set changed completely in the dark in under thirty seconds.",
    "An actor's voice has to reach the very last row.",
    "The script arrived the night before the first reading.",
    "He said the hardest part was standing still and doing nothing.",
    "The understudy went on with two hours of warning and was brilliant.",
    "Drama school taught me how to breathe before anything else.",
    "The best scenes feel like they are happening for the first time.",
    "She turned down the big film to stay with the theatre company.",
    "Playing a real person comes with a huge responsibility.",
    "The audience stood up before the curtain had even fallen.",
    "He spent weeks learning to juggle for a two minute scene.",
    "A good director gives actors the freedom to make mistakes.",
    "Voice acting looks easy until you try to sound afraid.",
    "The tour went through eleven cities in nine weeks.",
    "She keeps a notebook with every note the director ever gave her.",
    "The last performance is always the saddest night of the run.",
)

BACKCHANNELS: tuple[str, ...] = (
    "Mm-hm.",
    "Right.",
    "I see.",
    "Yeah.",
    "Okay.",
    "Sure.",
    "Really?",
    "Uh-huh.",
    "Yes, exactly.",
    "Hmm, maybe.",
    "Oh, I see.",
    "That's true.",
    "Right, right.",
    "Yeah, okay.",
    "Fair enough.",
)

OPENERS: tuple[str, ...] = ("Well,", "I mean,", "You know,", "And", "So", "But", "Honestly,", "Look,")

#: split -> topic sentences
TOPICS: dict[str, tuple[str, ...]] = {"train": POLITICS, "test": ACTING}

#: words never emphasised (function words)
FUNCTION_WORDS: frozenset[str] = frozenset(
    "a an the and or but so of to in on at for with by from up is are was were be been it its they them "
    "their there this that these those he she his her him we our you your i my me not no do does did has "
    "have had will would can could should than then as if about into only just very more most much even "
    "still every each what who why how when where which after before over under again also too far".split()
)
