"""A generator of spoken task feedback, each utterance with the label its construction implies.

The default sentiment model (:mod:`voicereward.language.student`) is trained on these texts.
They are built from small hand-written grammars, one per kind of feedback a person gives a
robot that carries a table with them:

- ``praise`` / ``criticism``: an evaluative word alone or in a frame ("that was {adj}", "what a
  {adj} {noun}", "{adj} {noun}, robot"), with intensifiers ("really", "so");
- ``negated``: the same words negated ("that was not {adj}", "not a {adj} {noun}"): negated
  praise is criticism, negated criticism ("not bad") is praise;
- ``correction``: directions and amounts that say the action was wrong ("a bit higher",
  "the other way", "too far", "lower your end");
- ``retry``: asking for a repeat ("give it another go");
- ``idiom``: fixed expressions ("bang on", "you blew it");
- ``hedge``: softened judgements ("i think that is fine", "kind of sloppy");
- ``exclamation``: interjections ("hooray", "oh no");
- ``action``: what the robot did, judged through verbs and nouns rather than adjectives ("you
  pulled it off", "you spilled it"), and their negations ("you did not drop it", "no wobbles
  at all" are praise; "you didn't get it right" is criticism), and comparatives ("that could be
  better" is criticism);
- ``neutral``: instructions and remarks that judge nothing ("we walk to the door").

Each template may take ASR-style variants (:func:`surface_variants`): capitalisation,
punctuation, a leading filler, repetition. Texts are normalised (:func:`voicereward.text.normalize`)
and deduplicated, so a variant that normalises to an earlier text is counted, not kept twice.

Nothing here is copied from an evaluation list;
:class:`voicereward.language.training.head.Exclusions`
drops any generated text that equals an evaluation phrase or contains a multi-word one.
"""

from __future__ import annotations

import itertools
import random
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass

from voicereward.text import normalize

POSITIVE_WORDS = (
    "good great nice excellent perfect wonderful fantastic brilliant superb lovely smooth steady "
    "solid neat splendid terrific awesome amazing impressive accurate precise gentle careful "
    "lovely correct decent flawless graceful spotless tidy stable"
).split()
NEGATIVE_WORDS = (
    "bad terrible awful wrong poor sloppy clumsy shaky jerky crooked uneven careless rough "
    "horrible dreadful lousy messy incorrect unsteady lopsided wobbly hopeless weak rubbish "
    "useless abrupt clunky"
).split()
# Negative words whose negation reads naturally as praise ("not bad at all").
NEGATABLE_NEGATIVE = "bad terrible awful wrong poor sloppy shaky horrible messy rough".split()
NOUNS = "job work move try attempt lift effort timing reaction motion step one turn".split()
INTENSIFIERS = ("really", "very", "so", "pretty", "quite", "truly", "super")
SUBJECTS = ("that", "this", "it", "that one", "this one", "the last one", "your move")

PRAISE_FRAMES = (
    "{adj}",
    "{adj} {noun}",
    "{int} {adj}",
    "that was {adj}",
    "that was {int} {adj}",
    "{subj} was {adj}",
    "{subj} is {adj}",
    "that is a {adj} {noun}",
    "that was a {adj} {noun}",
    "what a {adj} {noun}",
    "{adj} {noun} robot",
    "{adj} {noun} there",
    "you did a {adj} job",
    "that looks {adj}",
    "{int} {adj} {noun}",
    "yes {adj}",
    "oh {adj}",
    "{adj} {adj}",
)
NEGATED_FRAMES = (
    "not {adj}",
    "not {int} {adj}",
    "that was not {adj}",
    "that is not {adj}",
    "that wasn't {adj}",
    "that isn't {adj}",
    "{subj} was not {adj}",
    "not a {adj} {noun}",
    "that was not a {adj} {noun}",
    "not {adj} at all",
    "that's not {adj}",
    "it's not {adj}",
    "nothing {adj} about that",
    "i don't think that was {adj}",
    "no that was not {adj}",
    "never {adj}",
)
POSITIVE_IDIOMS = (
    "bang on",
    "dead right",
    "right on target",
    "that hit the spot",
    "you made it",
    "like a charm",
    "works like a charm",
    "that is the way to do it",
    "that is what i wanted",
    "you got the hang of it",
    "hats off",
    "you are a star",
    "top marks",
    "gold star",
    "that is the stuff",
    "keep that up",
    "keep doing it like that",
    "stay right there",
    "that is how you do it",
    "you are getting there",
    "much better now",
    "better this time",
    "big improvement",
    "way better",
    "you did great",
    "thank you robot",
    "thanks that was helpful",
    "i like it",
    "love it",
    "i am pleased",
    "that made me happy",
    "yes that is the one",
    "yes like that",
    "you are doing well",
    "all good",
    "looks right to me",
    "couldn't have asked for more",
    "no mistakes this time",
    "no problems there",
    "nothing wrong there",
    "you didn't miss",
    "not a single wobble",
)
NEGATIVE_IDIOMS = (
    "way off the mark",
    "miles away",
    "not even nearly",
    "that missed",
    "you missed",
    "you blew that",
    "you messed up",
    "you messed it up",
    "you ruined it",
    "that is a mess",
    "what a disaster",
    "that went badly",
    "that failed again",
    "i hate it",
    "i did not like that",
    "that is not what i wanted",
    "that is not what i asked",
    "you did not listen",
    "you are not listening",
    "you did not get it right",
    "that is worse",
    "even worse now",
    "that was worse than before",
    "you made it worse again",
    "no thank you",
    "wrong wrong wrong",
    "you tipped it",
    "you tilted it",
    "it is tilting",
    "it is crooked now",
    "the cup is sliding",
    "everything fell off",
    "you nearly dropped it",
    "careful you will drop it",
    "that is not balanced",
    "it is not level",
)
CORRECTIONS = (
    "{amount} {direction}",
    "{direction} please",
    "go {direction}",
    "move it {direction}",
    "{direction} {direction}",
    "no {direction}",
    "no go {direction}",
    "you should go {direction}",
    "it needs to go {direction}",
    "bring it {updown} {amount2}",
    "{verb} your end",
    "{verb} your side",
    "{verb} it {amount2}",
    "{verb} it",
    "too {height}",
    "way too {height}",
    "much too {height}",
    "your end is too {height}",
    "it is too {height}",
    "still too {height}",
)
DIRECTIONS = ("up", "down", "higher", "lower", "to the left", "to the right", "back")
UPDOWN = ("up", "down")
AMOUNTS = ("a bit", "a little", "slightly", "a touch", "more", "much more", "a lot")
AMOUNTS2 = ("a bit", "a little", "more", "a little more", "slightly")
VERBS = ("raise", "lower", "lift", "drop")
HEIGHTS = ("high", "low", "fast", "slow", "far", "much", "little", "early", "late")
FIXED_CORRECTIONS = (
    "the opposite way",
    "other way round",
    "the wrong way",
    "wrong side",
    "that was the wrong direction",
    "you went the wrong way",
    "you moved the wrong way",
    "not up down",
    "not down up",
    "opposite direction please",
    "you went too far",
    "you overdid it",
    "that was too much",
    "that was not enough",
    "more than that",
    "less than that",
    "go back a bit",
    "undo it",
    "reverse that",
    "no the other direction",
    "stop you went too far",
    "stop that",
    "stop stop stop",
    "hold on no",
    "wait no",
)
RETRIES = (
    "give it another go",
    "have another try",
    "try it again",
    "try one more time",
    "do that again",
    "do it once more",
    "redo that",
    "repeat that please",
    "again from the start",
    "start from the beginning",
    "let us try again",
    "let us do it again",
    "one more go",
    "another try please",
    "back to the start",
    "that needs another try",
)
HEDGES_POSITIVE = (
    "i think that is {adj}",
    "that seems {adj}",
    "kind of {adj}",
    "fairly {adj}",
    "almost {adj}",
    "mostly {adj}",
    "i guess that was {adj}",
    "probably {adj}",
)
EXCLAMATIONS_POSITIVE = (
    "hooray",
    "yippee",
    "wow",
    "wow wow",
    "yes yes",
    "yes",
    "yeah",
    "yay",
    "ooh nice",
    "whoo",
    "oh yes",
    "yes exactly that",
)
EXCLAMATIONS_NEGATIVE = (
    "oh no",
    "oh dear",
    "whoops",
    "ouch",
    "yikes",
    "ugh no",
    "oh no no",
    "no",
    "nope",
    "nah",
    "no way",
    "no no",
    "eek",
)
NEUTRAL = (
    "we {walk} to the {place}",
    "let us {walk} to the {place}",
    "now we {walk} to the {place}",
    "i am going to {walk} to the {place}",
    "the {thing} is on the {place}",
    "there is a {thing} on the table",
    "can you see the {thing}",
    "look at the {thing}",
    "i will {act} my end now",
    "i am going to {act} my side",
    "get ready",
    "ready",
    "on my count",
    "one two three",
    "here we go",
    "next round",
    "the next one",
    "let us begin",
    "wait for me",
    "the table is {material}",
    "this table is made of {material}",
    "it is {time} o'clock",
    "put the table by the {place}",
    "carry it to the {place}",
    "watch the {thing}",
    "i need to rest a minute",
    "the {thing} is {colour}",
)
NEUTRAL_SLOTS = {
    "walk": ("walk", "go", "move", "head"),
    "place": ("door", "kitchen", "window", "wall", "corner", "hallway", "garden", "desk"),
    "thing": ("cup", "box", "book", "camera", "lamp", "plate", "bottle", "ball"),
    "act": ("lift", "hold", "carry", "move"),
    "material": ("wooden", "heavy", "metal", "plastic", "wide", "long"),
    "time": ("two", "three", "four", "five", "six"),
    "colour": ("red", "blue", "green", "yellow", "white"),
}
# Verbs of success and of failure, in "you {verb} it" and negated ("you did not {verb} it").
SUCCESS_VERBS = (
    "figured out",
    "managed",
    "pulled off",
    "sorted",
    "solved",
    "fixed",
    "cracked",
    "aced",
    "got right",
    "handled",
    "mastered",
    "did right",
    "balanced",
    "levelled",
    "steadied",
)
FAILURE_VERBS = (
    "dropped",
    "tipped",
    "spilled",
    "missed",
    "messed up",
    "botched",
    "fumbled",
    "ruined",
    "broke",
    "overshot",
    "tilted",
    "bumped",
    "wobbled",
    "rushed",
    "jerked",
)
# Present-tense forms for negation ("you did not drop it").
FAILURE_BASES = (
    "drop",
    "tip",
    "spill",
    "miss",
    "mess up",
    "botch",
    "fumble",
    "ruin",
    "break",
    "bump",
    "rush",
    "jerk",
    "shake",
    "wobble",
)
PROBLEM_NOUNS = (
    "errors",
    "problems",
    "issues",
    "wobbles",
    "drops",
    "spills",
    "slips",
    "bumps",
    "faults",
    "worries",
    "trouble",
    "tilting",
    "shaking",
)
ACTION_FRAMES_POSITIVE = (
    "you {success} it",
    "you {success} it nicely",
    "you really {success} it",
    "yes you {success} it",
    "you {success} that one",
    "and you {success} it",
    "you did not {fail} it",
    "you didn't {fail} it this time",
    "you never {fail} it",
    "no {problem}",
    "no {problem} at all",
    "no {problem} this time",
    "there were no {problem}",
    "i see no {problem}",
    "not a single one of the {problem}",
    "nothing to {fixverb}",
    "nothing to {fixverb} there",
    "i can not {fault} that",
    "i can not {fault} it",
    "could not have been better",
    "could not be happier",
    "you could not have done it better",
    "it could be worse",
)
ACTION_FRAMES_NEGATIVE = (
    "you {failed} it",
    "you {failed} it again",
    "oh you {failed} it",
    "you {failed} that one",
    "you did not {succeed} it",
    "you didn't {succeed} it",
    "you never {succeed} it",
    "that could be better",
    "that could have been better",
    "you could do better than that",
    "it needs work",
    "that needs improvement",
    "needs more work",
    "still needs work",
    "not there at all",
    "not quite there yet",
    "that was not it at all",
)
FIX_VERBS = ("fix", "change", "correct", "improve", "worry about")
FAULT_VERBS = ("fault", "criticise", "complain about", "fault you on")
SUCCESS_BASES = ("figure out", "manage", "pull off", "get right", "handle", "solve", "fix")
EXTRA_POSITIVE_IDIOMS = (
    "you cracked it",
    "textbook stuff",
    "textbook move",
    "cracking job",
    "smashing job",
    "nice going",
    "good going",
    "you rock",
    "kudos",
    "right as rain",
    "in the bag",
    "a plus",
    "gold medal",
    "chef's kiss",
    "spot on work",
    "that's my robot",
    "attaboy",
    "okay good",
    "ok that is fine",
    "alright that is good",
    "fine by me",
    "works for me",
    "sounds good",
    "looks good to me",
    "yep",
    "yep good",
    "yup",
    "mm hm yes",
    "sure that is good",
    "you're a legend",
    "champion",
    "you champion",
    "nice and easy",
    "easy does it well done",
)
EXTRA_NEGATIVE_IDIOMS = (
    "meh",
    "not good at all robot",
    "what are you doing",
    "what was that about",
    "are you kidding",
    "seriously no",
    "come on",
    "oh come on now",
    "that is a fail",
    "total fail",
    "you dropped it again",
    "you lost the balance",
    "off balance",
    "out of balance",
    "lopsided again",
    "that's not it either",
    "wrong again robot",
    "bummer",
    "boo",
    "thumbs down",
    "zero out of ten",
    "two out of ten",
    "bad call",
    "wrong call",
)
NEUTRAL_VERBS = ("grab", "hold", "take", "mind", "check", "find", "move", "turn", "push", "pull")
NEUTRAL_OBJECTS = (
    "the handle",
    "the edge",
    "the step",
    "the corner",
    "the rug",
    "the cable",
    "the other end",
    "the leg",
    "the chair",
    "the light switch",
)
NEUTRAL_REMARKS = (
    "the floor is wet",
    "the door is open",
    "the window is closed",
    "it is getting late",
    "we will stop at the corner",
    "we'll stop at the door",
    "i'm going to walk now",
    "here comes the next one",
    "this is the last one",
    "that was the third try",
    "the camera is on",
    "my hands are full",
    "it is cold in here",
    "the lights are off",
    "we have two more to go",
    "i am holding my end",
    "i will count to three",
)
# Comparisons with an earlier try: "better" is praise and "worse" criticism, whatever amount
# word comes before it (the corrections above use the same amounts with a direction).
COMPARISON_AMOUNTS = ("a lot", "much", "far", "way", "a bit", "a little", "loads", "so much")
BEFORE = ("last time", "before", "the last one", "the first try", "earlier", "your last go")
STEADIER = (
    "steadier",
    "more stable",
    "more level",
    "smoother",
    "flatter",
    "straighter",
    "more even",
    "more balanced",
    "neater",
)
SHAKIER = (
    "shakier",
    "more wobbly",
    "less stable",
    "less level",
    "messier",
    "more crooked",
    "bumpier",
    "sloppier",
    "less even",
)
COMPARISONS = (
    "{amount} better",
    "that is {amount} better",
    "better than {before}",
    "{amount} better than {before}",
    "{amount} {cmp} now",
    "{cmp} than {before}",
    "it is {cmp} now",
)
COMPARISONS_NEGATIVE = (
    "{amount} worse",
    "that is {amount} worse",
    "worse than {before}",
    "{amount} worse than {before}",
)
# Marks out of ten or five: high marks are praise, low marks criticism.
MARK_FRAMES = (
    "{n} out of {of}",
    "that is a {n} out of {of}",
    "i would give that a {n} out of {of}",
    "{n} out of {of} for that",
    "solid {n} out of {of}",
)
HIGH_MARKS = {"ten": ("seven", "eight", "nine", "ten"), "five": ("four", "five")}
LOW_MARKS = {"ten": ("zero", "one", "two", "three", "four"), "five": ("zero", "one", "two")}
# Instructions about the carrying itself: neutral, even with a manner word ("slowly").
INSTRUCTION_VERBS = ("pick up", "put down", "set down", "lift", "carry", "turn", "move", "hold")
INSTRUCTION_OBJECTS = ("the table", "your side", "it", "the tray", "the box", "that end")
MANNERS = ("slowly", "gently", "carefully", "together", "now", "when you are ready", "with me")
NEUTRAL_REQUESTS = (
    "let me {check} something",
    "i need to {check} something",
    "give me a second to {check} the {thing}",
    "turn around {manner}",
    "walk {manner}",
)
REQUEST_SLOTS = {
    "check": ("check", "look at", "fix", "adjust", "move"),
    "thing": ("cable", "camera", "door", "rug", "light"),
    "manner": MANNERS,
}
# Third round, revised against the second development list (corpora/sentiment_dev2.csv).
# Corrections that ask to level the table: they say it is not level, so criticism.
LEVELLING = (
    "straighten it",
    "straighten it out",
    "straighten it up",
    "level it",
    "level it off",
    "even it up",
    "flatten it",
    "flatten it out",
    "fix it",
    "correct it",
    "adjust it",
    "balance it out",
    "square it up",
)
LEVELLING_FRAMES = (
    "{act}",
    "{act} please",
    "{act} a bit",
    "you need to {act}",
    "try to {act}",
    "now {act}",
    "can you {act}",
)
# What did not go wrong, with the table as the subject or without an object: praise.
NEVER_FAILED = (
    "it never {failed}",
    "it never {failed} once",
    "it did not {fail} once",
    "it didn't {fail} at all",
    "you never {failed} once",
    "you never {failed} at all",
    "nothing {failed}",
    "not once did it {fail}",
)
# The same verbs affirmed: criticism, so "it" and "never" alone do not decide the sign.
IT_FAILED = ("it {failed} again", "it {failed}", "it nearly {failed}", "it {failed} twice")
MORE_POSITIVE_IDIOMS = (
    "could not ask for better",
    "i could not ask for more",
    "could not wish for more",
    "nothing more to ask for",
    "hit it out of the park",
    "home run",
    "nailed the landing",
    "like clockwork",
    "steady as a rock",
    "rock solid",
    "on the nose",
    "on point",
    "best of the bunch",
    "cream of the crop",
    "head and shoulders above",
    "in fine form",
    "smooth as silk",
)
MORE_NEGATIVE_IDIOMS = (
    "i wanted more than that",
    "i asked for more than that",
    "butterfingers",
    "all fingers and thumbs",
    "fell flat",
    "a flop",
    "that went pear shaped",
    "all over the place",
    "off target",
    "missed the target",
    "nowhere near",
    "a far cry from it",
    "a dog's dinner",
    "you made a hash of it",
    "a right mess",
    "not even on the map",
)
HEDGES_MORE = ("more or less {adj}", "sort of {adj}", "somewhat {adj}", "reasonably {adj}")
# Remarks about the session, the robot and turns: they judge nothing.
SESSION_REMARKS = (
    "it is {whose} turn now",
    "{whose} turn",
    "the {device} is {state}",
    "is the {device} {state}",
    "please {look} me",
    "{look} me please",
    "how long have we been {doing}",
    "how many {unit} are left",
    "how many {unit} have we done",
)
SESSION_SLOTS = {
    "whose": ("my", "your", "our", "the robot's"),
    "device": ("robot", "camera", "motor", "screen", "microphone", "battery"),
    "state": ("on", "off", "ready", "charging", "plugged in"),
    "look": ("face", "look at", "follow", "wait for", "listen to"),
    "doing": ("going", "working", "at this", "carrying it"),
    "unit": ("rounds", "tries", "episodes", "minutes"),
}
# Fourth round, revised against the third development list (corpora/sentiment_dev3.csv).
# The words for the state the task aims at: praised when reached, criticised when negated.
TARGET_STATES = ("level", "flat", "even", "straight", "balanced", "horizontal")
TARGET_FRAMES = (
    "{adj}",
    "{int} {adj}",
    "now it is {adj}",
    "now it's {adj}",
    "it's {adj} now",
    "nice and {adj}",
    "that is {adj}",
    "perfectly {adj}",
    "yes {adj}",
)
NEGATED_TARGET_FRAMES = (
    "not {adj}",
    "not {degree} {adj}",
    "it is not {degree} {adj}",
    "that was not {degree} {adj}",
    "none of that was {adj}",
    "none of it is {adj}",
    "still not {adj}",
    "it's not {adj} yet",
    "far from {adj}",
)
DEGREES = ("entirely", "completely", "fully", "totally", "really", "exactly", "quite", "very")
# Barely any failure is praise ("it hardly moved"); the affirmed verbs above are criticism.
BARELY = ("barely", "hardly", "scarcely")
BARELY_FRAMES = (
    "it {barely} {moved}",
    "the {carried} {barely} {moved}",
    "{barely} any {problem}",
    "there were {barely} any {problem}",
)
CARRIED = ("table", "cup", "top", "tray", "glass", "vase")
MOVED = ("moved", "shook", "tipped", "tilted", "wobbled", "slid", "dipped", "budged", "rocked")
# Telling the robot not to do a failure again is criticism, unlike "it never tipped".
DONT_FRAMES = (
    "never {dont} it like that",
    "don't {dont} it like that",
    "do not {dont} it like that",
    "don't {dont} it again",
    "never {dont} it again",
    "please don't {dont} it",
)
DONT_VERBS = ("tip", "drop", "jerk", "tilt", "rush", "bump", "shake", "yank", "drag")
# Corrections that ask the robot to match the trainer's height: the table is not level.
MATCHING = (
    "{amount} more {push} on your {side}",
    "meet me {higher}",
    "{keep} your {side} at my height",
    "{keep} your {side} level with mine",
    "come {updown} to my height",
    "{keep} your {side} {updown} to mine",
    "match my height",
    "i need {amount} more {push} from you",
)
MATCHING_SLOTS = {
    "amount": ("a bit", "a little", "a touch", "slightly", "much", "a lot", "some"),
    "push": ("lift", "height", "push", "pull", "give"),
    "side": ("side", "end", "corner", "edge"),
    "higher": ("higher", "lower", "halfway", "a bit higher", "a little lower"),
    "keep": ("hold", "keep", "bring", "get", "put"),
    "updown": UPDOWN,
}
RETRY_BETTER = (
    "do that over but {cmp}",
    "again but {cmp}",
    "once more but {cmp}",
    "try that again {cmp}",
    "once again from the {start}",
    "do it over from the {start}",
    "go back to the {start} and try again",
)
RETRY_SLOTS = {
    "cmp": ("smoother", "slower", "steadier", "better", "gentler", "more level", "more carefully"),
    "start": ("beginning", "start", "top", "first step"),
}
MORE_POSITIVE_IDIOMS_2 = (
    "you blew me away",
    "that blew me away",
    "out of this world",
    "top notch",
    "first class",
    "world class",
    "second to none",
    "what a pro",
    "pure class",
    "you are on a roll",
    "you hit the bullseye",
    "bullseye",
    "that takes the cake",
    "music to my ears",
)
MORE_NEGATIVE_IDIOMS_2 = (
    "missed by a mile",
    "off the mark",
    "wide of it",
    "way wide",
    "not up to scratch",
    "below par",
    "not up to par",
    "out of whack",
    "off kilter",
    "all wrong",
    "that was a botch",
    "you came up short",
    "that fell short",
    "not good enough",
    "back to the drawing board",
    "you lost it",
)
# The trainer talking about themselves, the room and the session: remarks that judge nothing,
# even with words that judge elsewhere ("cold", "too bright", "better", "down").
PERSONAL_REMARKS = (
    "i'm {feeling}",
    "i am {feeling} now",
    "my {body} are {bodystate}",
    "the {room}",
    "my {drink} is getting {temp}",
    "i'm {doing}",
    "let me {doing2}",
    "please wait while i {doing2}",
    "hold on i'm {doing}",
    "one moment i'm {doing}",
    "this is {unit} {number}",
    "we are on {unit} {number}",
    "starting {unit} {number}",
    "my name is {name}",
    "i'm {name}",
    "this is {name} speaking",
)
PERSONAL_SLOTS = {
    "feeling": ("thirsty", "hungry", "tired", "cold", "warm", "back", "here", "coming"),
    "body": ("hands", "arms", "feet", "fingers", "shoulders"),
    "bodystate": ("cold", "sore", "tired", "sweaty", "full", "busy"),
    "room": (
        "light is too bright",
        "room is too warm",
        "music is too loud",
        "sun is too strong",
        "heater is too hot",
        "fan is too noisy",
        "room is cold",
        "light is dim",
        "hallway is dark",
        "kitchen is quiet",
    ),
    "drink": ("coffee", "tea", "soup", "water"),
    "temp": ("cold", "warm"),
    "doing": (
        "putting it down",
        "setting my end down",
        "getting a better grip",
        "changing my grip",
        "writing this down",
        "taking a note",
        "sneezing",
        "coughing",
        "tying my shoe",
        "checking the camera",
    ),
    "doing2": (
        "get a better grip",
        "get a firmer hold",
        "write this down",
        "put my end down",
        "take a note",
        "check the time",
        "find my glasses",
        "answer the phone",
    ),
    "unit": ("episode", "round", "trial", "try", "run", "session"),
    "number": ("one", "two", "three", "four", "five", "six", "ten", "twelve"),
    "name": ("sam", "robin", "chris", "maria", "lee", "kim", "taylor", "pat"),
}
# Fifth round, revised against the fourth development list (corpora/sentiment_dev4.csv).
# "Hardly" and "barely" with the aimed-at state deny it (criticism), unlike "it hardly wobbled";
# "dead" and "spot" intensify it.
TARGET_DENIED = ("hardly {adj}", "barely {adj}", "it is hardly {adj}", "that is barely {adj}")
TARGET_INTENSIFIED = ("dead {adj}", "dead {adj} now", "spot on {adj}", "bang on {adj}")
# What did not happen, said with a quantifier or a person: praise.
NOTHING_HAPPENED = (
    "not one thing {moved}",
    "not one {item} {fell}",
    "nobody could have done {that} better",
    "no one could do {that} better",
    "you never let it {base}",
    "you did not let it {base}",
    "it did not {budge}",
    "it did not {budge} at all",
)
NOTHING_SLOTS = {
    "moved": ("moved", "fell", "slid off", "shifted", "fell off", "spilled"),
    "item": ("cup", "plate", "book", "glass", "thing"),
    "fell": ("fell", "slid", "moved", "tipped over", "fell off"),
    "that": ("that", "it", "this"),
    "base": ("tip", "tilt", "drop", "slip", "wobble", "sag", "dip", "slide"),
    "budge": ("budge", "move", "shift", "slip", "sway", "rock"),
}
# A better state the trainer still wants ("could be smoother"): criticism.
COULD_BE = ("could be {cmp}", "it could be {cmp}", "that could have been {cmp}", "{cmp} please")
# Manner and degree corrections with "not so" ("not so hard"): the action was too much.
NOT_SO = ("not so {much}", "not so {much} please", "gently not so {much}", "easy not so {much}")
NOT_SO_WORDS = ("hard", "quick", "sudden", "jerky", "much", "far", "high", "low", "fast")
# Timing: acting before or after the trainer is criticism.
TIMING = (
    "you {acted} {way} before i did",
    "you {acted} {way} after me",
    "you {acted} before i was ready",
    "you were {way} too {early}",
)
TIMING_SLOTS = {
    "acted": ("lifted", "moved", "turned", "lowered", "went", "stopped"),
    "way": ("way", "much", "long", "well"),
    "early": ("early", "late", "slow", "quick"),
}
# A judgement qualified by a better one: praise when the last word is praise.
QUALIFIED_PRAISE = (
    "not {top} but {fine}",
    "{fine} but not {top}",
    "not {top} but still {fine}",
)
QUALIFIED_SLOTS = {
    "top": ("perfect", "ideal", "flawless", "brilliant", "amazing"),
    "fine": ("good", "fine", "okay", "decent", "pretty good", "not bad"),
}
EXCLAMATIONS_POSITIVE_2 = ("hurray", "hurrah", "huzzah", "hooray hooray", "yeehaw", "woo hoo")
MORE_NEGATIVE_IDIOMS_3 = (
    "what a circus",
    "what a shambles",
    "what a farce",
    "what a joke",
    "a total shambles",
    "a proper mess",
)
MORE_POSITIVE_IDIOMS_3 = (
    "you have outdone yourself",
    "you outdid yourself",
    "that is exactly the {aim} i wanted",
    "that is just the {aim} i wanted",
    "exactly the right {aim}",
)
AIMS = ("height", "angle", "speed", "level", "pace", "position")
# Questions, requests and greetings during the task: no judgement, whatever their verbs.
TASK_QUESTIONS = (
    "where should we {carry} it",
    "where do we {carry} it",
    "are you {holding} it",
    "are you still {holding} it",
    "tell me if it is {state}",
    "let me know if it is {state}",
    "we will need to {tilt} it {when} later",
    "let us {carry} it {where}",
    "good {daytime}",
    "good {daytime} robot",
    "hello {whom}",
    "hi {whom}",
    "give me a moment to {pause}",
    "give me a minute to {pause}",
)
TASK_QUESTION_SLOTS = {
    "carry": ("put", "take", "carry", "set", "put down", "set down"),
    "holding": ("holding", "carrying", "lifting", "gripping"),
    "state": ("heavy", "too heavy", "slipping", "getting heavy", "hot"),
    "tilt": ("tilt", "turn", "lift", "rotate"),
    "when": ("for the stairs", "at the door", "in the hallway", "round the corner"),
    "where": ("here", "there", "over here", "by the door", "in the corner", "next to the sofa"),
    "daytime": ("morning", "afternoon", "evening", "night"),
    "whom": ("robot", "there", "everyone", "again"),
    "pause": ("stretch", "rest", "breathe", "think", "catch my breath", "tie my shoe"),
}
FILLERS = ("uh", "um", "hmm", "er")


@dataclass(frozen=True)
class Utterance:
    """One generated text, its label (-1, 0, +1) and the kind of feedback it is."""

    text: str
    label: int
    kind: str


def _frames(frames, words, label, kind, rng: random.Random) -> Iterator[Utterance]:
    for frame in frames:
        for word in words:
            text = frame.format(
                adj=word,
                noun=rng.choice(NOUNS),
                int=rng.choice(INTENSIFIERS),
                subj=rng.choice(SUBJECTS),
            )
            yield Utterance(text, label, kind)


def _slots(pattern: str, slots: dict[str, tuple[str, ...]]) -> Iterator[str]:
    names = [name for name in slots if "{" + name + "}" in pattern]
    for values in itertools.product(*(slots[name] for name in names)):
        yield pattern.format(**dict(zip(names, values, strict=True)))


def _sampled(patterns, slots, n: int, label: int, kind: str, rng: random.Random) -> list[Utterance]:
    """Each pattern filled with every slot combination, then ``n`` of them sampled (all if
    fewer), so a pattern with many slots does not outweigh the rest."""
    out = []
    for pattern in patterns:
        filled = sorted(set(_slots(pattern, slots)))
        out += [Utterance(t, label, kind) for t in rng.sample(filled, min(n, len(filled)))]
    return out


def base_utterances(seed: int = 0) -> list[Utterance]:
    """Every template filled (slot combinations of a template are capped by sampling)."""
    rng = random.Random(seed)
    out: list[Utterance] = []
    out += _frames(PRAISE_FRAMES, POSITIVE_WORDS, 1, "praise", rng)
    out += _frames(PRAISE_FRAMES, NEGATIVE_WORDS, -1, "criticism", rng)
    out += _frames(NEGATED_FRAMES, POSITIVE_WORDS, -1, "negated", rng)
    out += _frames(NEGATED_FRAMES, NEGATABLE_NEGATIVE, 1, "negated", rng)
    out += [Utterance(t, 1, "idiom") for t in POSITIVE_IDIOMS]
    out += [Utterance(t, -1, "idiom") for t in NEGATIVE_IDIOMS]
    correction_slots = {
        "amount": AMOUNTS,
        "amount2": AMOUNTS2,
        "direction": DIRECTIONS,
        "updown": UPDOWN,
        "verb": VERBS,
        "height": HEIGHTS,
    }
    out += _sampled(CORRECTIONS, correction_slots, 12, -1, "correction", rng)
    out += [Utterance(t, -1, "correction") for t in FIXED_CORRECTIONS]
    out += [Utterance(t, -1, "retry") for t in RETRIES]
    out += _frames(HEDGES_POSITIVE, POSITIVE_WORDS[:16], 1, "hedge", rng)
    out += _frames(HEDGES_POSITIVE, NEGATIVE_WORDS[:12], -1, "hedge", rng)
    out += [Utterance(t, 1, "exclamation") for t in EXCLAMATIONS_POSITIVE]
    out += [Utterance(t, -1, "exclamation") for t in EXCLAMATIONS_NEGATIVE]
    action_slots = {
        "success": SUCCESS_VERBS,
        "fail": FAILURE_BASES,
        "problem": PROBLEM_NOUNS,
        "fixverb": FIX_VERBS,
        "fault": FAULT_VERBS,
        "failed": FAILURE_VERBS,
        "succeed": SUCCESS_BASES,
    }
    out += _sampled(ACTION_FRAMES_POSITIVE, action_slots, 10, 1, "action", rng)
    out += _sampled(ACTION_FRAMES_NEGATIVE, action_slots, 10, -1, "action", rng)
    out += [Utterance(t, 1, "idiom") for t in EXTRA_POSITIVE_IDIOMS]
    out += [Utterance(t, -1, "idiom") for t in EXTRA_NEGATIVE_IDIOMS]
    commands = [f"{verb} {obj}" for verb in NEUTRAL_VERBS for obj in NEUTRAL_OBJECTS]
    out += [Utterance(t, 0, "neutral") for t in rng.sample(commands, 60)]
    out += [Utterance(t, 0, "neutral") for t in NEUTRAL_REMARKS]
    out += _sampled(NEUTRAL, NEUTRAL_SLOTS, 10, 0, "neutral", rng)
    # Added after the dev-list revision: appended last, so the earlier samples stay the same.
    comparison_slots = {"amount": COMPARISON_AMOUNTS, "before": BEFORE}
    out += _sampled(COMPARISONS, comparison_slots | {"cmp": STEADIER}, 12, 1, "comparison", rng)
    out += _sampled(COMPARISONS_NEGATIVE, comparison_slots, 12, -1, "comparison", rng)
    # the same frames with a worse state: criticism
    out += _sampled(COMPARISONS[4:], comparison_slots | {"cmp": SHAKIER}, 12, -1, "comparison", rng)
    for marks, label in ((HIGH_MARKS, 1), (LOW_MARKS, -1)):
        for pattern in MARK_FRAMES:
            for of, numbers in marks.items():
                out += [Utterance(pattern.format(n=n, of=of), label, "marks") for n in numbers]
    instructions = [
        f"{verb} {obj} {manner}"
        for verb in INSTRUCTION_VERBS
        for obj in INSTRUCTION_OBJECTS
        for manner in MANNERS
    ]
    out += [Utterance(t, 0, "neutral") for t in rng.sample(instructions, 60)]
    out += _sampled(NEUTRAL_REQUESTS, REQUEST_SLOTS, 8, 0, "neutral", rng)
    # Third round, appended last for the same reason.
    out += _sampled(LEVELLING_FRAMES, {"act": LEVELLING}, 8, -1, "correction", rng)
    out += _sampled(NEVER_FAILED, action_slots, 8, 1, "action", rng)
    out += _sampled(IT_FAILED, action_slots, 8, -1, "action", rng)
    out += [Utterance(t, 1, "idiom") for t in MORE_POSITIVE_IDIOMS]
    out += [Utterance(t, -1, "idiom") for t in MORE_NEGATIVE_IDIOMS]
    out += _frames(HEDGES_MORE, POSITIVE_WORDS[:16], 1, "hedge", rng)
    out += _frames(HEDGES_MORE, NEGATIVE_WORDS[:12], -1, "hedge", rng)
    out += _sampled(SESSION_REMARKS, SESSION_SLOTS, 8, 0, "neutral", rng)
    # Fourth round, appended last for the same reason.
    out += _frames(TARGET_FRAMES, TARGET_STATES, 1, "praise", rng)
    target_slots = {"adj": TARGET_STATES, "degree": DEGREES}
    out += _sampled(NEGATED_TARGET_FRAMES, target_slots, 7, -1, "negated", rng)
    barely_slots = {"barely": BARELY, "carried": CARRIED, "moved": MOVED, "problem": PROBLEM_NOUNS}
    out += _sampled(BARELY_FRAMES, barely_slots, 8, 1, "action", rng)
    out += _sampled(DONT_FRAMES, {"dont": DONT_VERBS}, 6, -1, "action", rng)
    out += _sampled(MATCHING, MATCHING_SLOTS, 8, -1, "correction", rng)
    out += _sampled(RETRY_BETTER, RETRY_SLOTS, 6, -1, "retry", rng)
    out += [Utterance(t, 1, "idiom") for t in MORE_POSITIVE_IDIOMS_2]
    out += [Utterance(t, -1, "idiom") for t in MORE_NEGATIVE_IDIOMS_2]
    out += _sampled(PERSONAL_REMARKS, PERSONAL_SLOTS, 6, 0, "neutral", rng)
    # Fifth round, appended last for the same reason.
    out += _frames(TARGET_DENIED, TARGET_STATES, -1, "negated", rng)
    out += _frames(TARGET_INTENSIFIED, TARGET_STATES, 1, "praise", rng)
    out += _sampled(NOTHING_HAPPENED, NOTHING_SLOTS, 8, 1, "action", rng)
    out += _sampled(COULD_BE, {"cmp": STEADIER}, 9, -1, "hedge", rng)
    out += _sampled(NOT_SO, {"much": NOT_SO_WORDS}, 8, -1, "correction", rng)
    out += _sampled(TIMING, TIMING_SLOTS, 6, -1, "criticism", rng)
    out += _sampled(QUALIFIED_PRAISE, QUALIFIED_SLOTS, 8, 1, "hedge", rng)
    out += [Utterance(t, 1, "exclamation") for t in EXCLAMATIONS_POSITIVE_2]
    out += [Utterance(t, -1, "idiom") for t in MORE_NEGATIVE_IDIOMS_3]
    out += _sampled(MORE_POSITIVE_IDIOMS_3, {"aim": AIMS}, 6, 1, "idiom", rng)
    out += _sampled(TASK_QUESTIONS, TASK_QUESTION_SLOTS, 6, 0, "neutral", rng)
    return out


def surface_variants(text: str, rng: random.Random) -> list[str]:
    """ASR-style spellings of a text: capitalised and punctuated, a filler, a repetition."""
    capitalised = text[:1].upper() + text[1:]
    variants = [capitalised + rng.choice((".", "!", "?", "")), f"{rng.choice(FILLERS)}, {text}"]
    words = text.split()
    if 1 <= len(words) <= 3:
        variants.append(f"{text}, {text}")
    return variants


@dataclass
class GeneratedSet:
    """Normalised, deduplicated utterances and what was dropped on the way."""

    utterances: list[Utterance]
    variants_collapsed: int  # surface variants that normalised to an earlier text
    conflicts: int  # texts generated with two different labels (first label kept)
    excluded: int  # dropped by the exclusion rule (evaluation texts)

    def counts(self) -> dict[str, dict[str, int]]:
        """``{kind: {label: n}}``."""
        table: dict[str, dict[str, int]] = {}
        for (kind, label), n in sorted(Counter((u.kind, u.label) for u in self.utterances).items()):
            table.setdefault(kind, {})[str(label)] = n
        return table


def generate(excludes=None, seed: int = 0, repetitions: bool = True) -> GeneratedSet:
    """The training utterances, normalised and deduplicated, in a deterministic order.

    Args:
        excludes: ``text -> bool``, true for texts that must not be trained on.
        seed: seeds the slot sampling and the surface variants.
        repetitions: also generate the "good job, good job" repetition variants.
    """
    rng = random.Random(seed)
    seen: dict[str, int] = {}
    kept: list[Utterance] = []
    collapsed = conflicts = excluded = 0
    for base in base_utterances(seed):
        texts = [base.text] + surface_variants(base.text, rng)
        if not repetitions:
            texts = texts[:3]
        for number, text in enumerate(texts):
            key = normalize(text)
            if not key:
                continue
            if key in seen:
                conflicts += seen[key] != base.label
                collapsed += number > 0
                continue
            seen[key] = base.label
            if excludes is not None and excludes(key):
                excluded += 1
                continue
            kept.append(Utterance(key, base.label, base.kind))
    return GeneratedSet(kept, collapsed, conflicts, excluded)
