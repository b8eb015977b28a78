"""The grammars of :mod:`voicereward.language.training.utterances`: word lists and frames.

A frame is a text with named slots (``"that was {adj}"``, ``"go {direction}"``); a ``*_SLOTS``
table gives the words each slot takes. Which frames are filled with which words, under which
label and kind, is decided in :func:`voicereward.language.training.utterances.base_utterances`.

Long lists are written as text blocks for :func:`_phrases`: one entry between ``|`` bars or
line ends (``"bang on | dead right"`` is ``("bang on", "dead right")``). The order of the
entries is part of the generated set: the generator draws its random slot fillings in table
order, so an entry inserted or moved changes the draws of everything generated after it.
"""

from __future__ import annotations


def _phrases(block: str) -> tuple[str, ...]:
    """The entries of a text block, in order: separated by ``|`` or line ends, each stripped."""
    entries = tuple(
        entry.strip() for line in block.strip().splitlines() for entry in line.split("|")
    )
    if "" in entries:
        raise ValueError(f"an empty entry in {block!r}")
    return entries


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

PRAISE_FRAMES = _phrases("""
    {adj} | {adj} {noun} | {int} {adj} | that was {adj} | that was {int} {adj} | {subj} was {adj}
    {subj} is {adj} | that is a {adj} {noun} | that was a {adj} {noun} | what a {adj} {noun}
    {adj} {noun} robot | {adj} {noun} there | you did a {adj} job | that looks {adj}
    {int} {adj} {noun} | yes {adj} | oh {adj} | {adj} {adj}
""")
NEGATED_FRAMES = _phrases("""
    not {adj} | not {int} {adj} | that was not {adj} | that is not {adj} | that wasn't {adj}
    that isn't {adj} | {subj} was not {adj} | not a {adj} {noun} | that was not a {adj} {noun}
    not {adj} at all | that's not {adj} | it's not {adj} | nothing {adj} about that
    i don't think that was {adj} | no that was not {adj} | never {adj}
""")
POSITIVE_IDIOMS = _phrases("""
    bang on | dead right | right on target | that hit the spot | you made it | like a charm
    works like a charm | that is the way to do it | that is what i wanted | you got the hang of it
    hats off | you are a star | top marks | gold star | that is the stuff | keep that up
    keep doing it like that | stay right there | that is how you do it | you are getting there
    much better now | better this time | big improvement | way better | you did great
    thank you robot | thanks that was helpful | i like it | love it | i am pleased
    that made me happy | yes that is the one | yes like that | you are doing well | all good
    looks right to me | couldn't have asked for more | no mistakes this time | no problems there
    nothing wrong there | you didn't miss | not a single wobble
""")
NEGATIVE_IDIOMS = _phrases("""
    way off the mark | miles away | not even nearly | that missed | you missed | you blew that
    you messed up | you messed it up | you ruined it | that is a mess | what a disaster
    that went badly | that failed again | i hate it | i did not like that
    that is not what i wanted | that is not what i asked | you did not listen
    you are not listening | you did not get it right | that is worse | even worse now
    that was worse than before | you made it worse again | no thank you | wrong wrong wrong
    you tipped it | you tilted it | it is tilting | it is crooked now | the cup is sliding
    everything fell off | you nearly dropped it | careful you will drop it | that is not balanced
    it is not level
""")
CORRECTIONS = _phrases("""
    {amount} {direction} | {direction} please | go {direction} | move it {direction}
    {direction} {direction} | no {direction} | no go {direction} | you should go {direction}
    it needs to go {direction} | bring it {updown} {amount2} | {verb} your end | {verb} your side
    {verb} it {amount2} | {verb} it | too {height} | way too {height} | much too {height}
    your end is too {height} | it is too {height} | still too {height}
""")
DIRECTIONS = ("up", "down", "higher", "lower", "to the left", "to the right", "back")
UPDOWN = ("up", "down")
AMOUNTS = ("a bit", "a little", "slightly", "a touch", "more", "much more", "a lot")
AMOUNTS2 = ("a bit", "a little", "more", "a little more", "slightly")
VERBS = ("raise", "lower", "lift", "drop")
HEIGHTS = ("high", "low", "fast", "slow", "far", "much", "little", "early", "late")
CORRECTION_SLOTS = {
    "amount": AMOUNTS,
    "amount2": AMOUNTS2,
    "direction": DIRECTIONS,
    "updown": UPDOWN,
    "verb": VERBS,
    "height": HEIGHTS,
}
FIXED_CORRECTIONS = _phrases("""
    the opposite way | other way round | the wrong way | wrong side | that was the wrong direction
    you went the wrong way | you moved the wrong way | not up down | not down up
    opposite direction please | you went too far | you overdid it | that was too much
    that was not enough | more than that | less than that | go back a bit | undo it | reverse that
    no the other direction | stop you went too far | stop that | stop stop stop | hold on no
    wait no
""")
RETRIES = _phrases("""
    give it another go | have another try | try it again | try one more time | do that again
    do it once more | redo that | repeat that please | again from the start
    start from the beginning | let us try again | let us do it again | one more go
    another try please | back to the start | that needs another try
""")
HEDGES_POSITIVE = _phrases("""
    i think that is {adj} | that seems {adj} | kind of {adj} | fairly {adj} | almost {adj}
    mostly {adj} | i guess that was {adj} | probably {adj}
""")
EXCLAMATIONS_POSITIVE = _phrases("""
    hooray | yippee | wow | wow wow | yes yes | yes | yeah | yay | ooh nice | whoo | oh yes
    yes exactly that
""")
EXCLAMATIONS_NEGATIVE = _phrases("""
    oh no | oh dear | whoops | ouch | yikes | ugh no | oh no no | no | nope | nah | no way | no no
    eek
""")
NEUTRAL = _phrases("""
    we {walk} to the {place} | let us {walk} to the {place} | now we {walk} to the {place}
    i am going to {walk} to the {place} | the {thing} is on the {place}
    there is a {thing} on the table | can you see the {thing} | look at the {thing}
    i will {act} my end now | i am going to {act} my side | get ready | ready | on my count
    one two three | here we go | next round | the next one | let us begin | wait for me
    the table is {material} | this table is made of {material} | it is {time} o'clock
    put the table by the {place} | carry it to the {place} | watch the {thing}
    i need to rest a minute | the {thing} is {colour}
""")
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
SUCCESS_VERBS = _phrases("""
    figured out | managed | pulled off | sorted | solved | fixed | cracked | aced | got right
    handled | mastered | did right | balanced | levelled | steadied
""")
FAILURE_VERBS = _phrases("""
    dropped | tipped | spilled | missed | messed up | botched | fumbled | ruined | broke | overshot
    tilted | bumped | wobbled | rushed | jerked
""")
# Present-tense forms for negation ("you did not drop it").
FAILURE_BASES = _phrases("""
    drop | tip | spill | miss | mess up | botch | fumble | ruin | break | bump | rush | jerk | shake
    wobble
""")
PROBLEM_NOUNS = _phrases("""
    errors | problems | issues | wobbles | drops | spills | slips | bumps | faults | worries
    trouble | tilting | shaking
""")
ACTION_FRAMES_POSITIVE = _phrases("""
    you {success} it | you {success} it nicely | you really {success} it | yes you {success} it
    you {success} that one | and you {success} it | you did not {fail} it
    you didn't {fail} it this time | you never {fail} it | no {problem} | no {problem} at all
    no {problem} this time | there were no {problem} | i see no {problem}
    not a single one of the {problem} | nothing to {fixverb} | nothing to {fixverb} there
    i can not {fault} that | i can not {fault} it | could not have been better
    could not be happier | you could not have done it better | it could be worse
""")
ACTION_FRAMES_NEGATIVE = _phrases("""
    you {failed} it | you {failed} it again | oh you {failed} it | you {failed} that one
    you did not {succeed} it | you didn't {succeed} it | you never {succeed} it
    that could be better | that could have been better | you could do better than that
    it needs work | that needs improvement | needs more work | still needs work | not there at all
    not quite there yet | that was not it at all
""")
FIX_VERBS = ("fix", "change", "correct", "improve", "worry about")
FAULT_VERBS = ("fault", "criticise", "complain about", "fault you on")
SUCCESS_BASES = ("figure out", "manage", "pull off", "get right", "handle", "solve", "fix")
ACTION_SLOTS = {
    "success": SUCCESS_VERBS,
    "fail": FAILURE_BASES,
    "problem": PROBLEM_NOUNS,
    "fixverb": FIX_VERBS,
    "fault": FAULT_VERBS,
    "failed": FAILURE_VERBS,
    "succeed": SUCCESS_BASES,
}
EXTRA_POSITIVE_IDIOMS = _phrases("""
    you cracked it | textbook stuff | textbook move | cracking job | smashing job | nice going
    good going | you rock | kudos | right as rain | in the bag | a plus | gold medal | chef's kiss
    spot on work | that's my robot | attaboy | okay good | ok that is fine | alright that is good
    fine by me | works for me | sounds good | looks good to me | yep | yep good | yup | mm hm yes
    sure that is good | you're a legend | champion | you champion | nice and easy
    easy does it well done
""")
EXTRA_NEGATIVE_IDIOMS = _phrases("""
    meh | not good at all robot | what are you doing | what was that about | are you kidding
    seriously no | come on | oh come on now | that is a fail | total fail | you dropped it again
    you lost the balance | off balance | out of balance | lopsided again | that's not it either
    wrong again robot | bummer | boo | thumbs down | zero out of ten | two out of ten | bad call
    wrong call
""")
NEUTRAL_VERBS = ("grab", "hold", "take", "mind", "check", "find", "move", "turn", "push", "pull")
NEUTRAL_OBJECTS = _phrases("""
    the handle | the edge | the step | the corner | the rug | the cable | the other end | the leg
    the chair | the light switch
""")
NEUTRAL_REMARKS = _phrases("""
    the floor is wet | the door is open | the window is closed | it is getting late
    we will stop at the corner | we'll stop at the door | i'm going to walk now
    here comes the next one | this is the last one | that was the third try | the camera is on
    my hands are full | it is cold in here | the lights are off | we have two more to go
    i am holding my end | i will count to three
""")
# Comparisons with an earlier try: "better" is praise and "worse" criticism, whatever amount
# word comes before it (the corrections above use the same amounts with a direction).
COMPARISON_AMOUNTS = ("a lot", "much", "far", "way", "a bit", "a little", "loads", "so much")
BEFORE = ("last time", "before", "the last one", "the first try", "earlier", "your last go")
COMPARISON_SLOTS = {"amount": COMPARISON_AMOUNTS, "before": BEFORE}
STEADIER = _phrases("""
    steadier | more stable | more level | smoother | flatter | straighter | more even
    more balanced | neater
""")
SHAKIER = _phrases("""
    shakier | more wobbly | less stable | less level | messier | more crooked | bumpier | sloppier
    less even
""")
COMPARISONS = _phrases("""
    {amount} better | that is {amount} better | better than {before} | {amount} better than {before}
    {amount} {cmp} now | {cmp} than {before} | it is {cmp} now
""")
COMPARISONS_NEGATIVE = _phrases("""
    {amount} worse | that is {amount} worse | worse than {before} | {amount} worse than {before}
""")
# Marks out of ten or five: high marks are praise, low marks criticism.
MARK_FRAMES = _phrases("""
    {n} out of {of} | that is a {n} out of {of} | i would give that a {n} out of {of}
    {n} out of {of} for that | solid {n} out of {of}
""")
HIGH_MARKS = {"ten": ("seven", "eight", "nine", "ten"), "five": ("four", "five")}
LOW_MARKS = {"ten": ("zero", "one", "two", "three", "four"), "five": ("zero", "one", "two")}
# Instructions about the carrying itself: neutral, even with a manner word ("slowly").
INSTRUCTION_VERBS = ("pick up", "put down", "set down", "lift", "carry", "turn", "move", "hold")
INSTRUCTION_OBJECTS = ("the table", "your side", "it", "the tray", "the box", "that end")
MANNERS = ("slowly", "gently", "carefully", "together", "now", "when you are ready", "with me")
NEUTRAL_REQUESTS = _phrases("""
    let me {check} something | i need to {check} something | give me a second to {check} the {thing}
    turn around {manner} | walk {manner}
""")
REQUEST_SLOTS = {
    "check": ("check", "look at", "fix", "adjust", "move"),
    "thing": ("cable", "camera", "door", "rug", "light"),
    "manner": MANNERS,
}
# Third round, revised against the second development list (corpora/sentiment_dev2.csv).
# Corrections that ask to level the table: they say it is not level, so criticism.
LEVELLING = _phrases("""
    straighten it | straighten it out | straighten it up | level it | level it off | even it up
    flatten it | flatten it out | fix it | correct it | adjust it | balance it out | square it up
""")
LEVELLING_FRAMES = _phrases("""
    {act} | {act} please | {act} a bit | you need to {act} | try to {act} | now {act}
    can you {act}
""")
# What did not go wrong, with the table as the subject or without an object: praise.
NEVER_FAILED = _phrases("""
    it never {failed} | it never {failed} once | it did not {fail} once | it didn't {fail} at all
    you never {failed} once | you never {failed} at all | nothing {failed} | not once did it {fail}
""")
# The same verbs affirmed: criticism, so "it" and "never" alone do not decide the sign.
IT_FAILED = ("it {failed} again", "it {failed}", "it nearly {failed}", "it {failed} twice")
MORE_POSITIVE_IDIOMS = _phrases("""
    could not ask for better | i could not ask for more | could not wish for more
    nothing more to ask for | hit it out of the park | home run | nailed the landing
    like clockwork | steady as a rock | rock solid | on the nose | on point | best of the bunch
    cream of the crop | head and shoulders above | in fine form | smooth as silk
""")
MORE_NEGATIVE_IDIOMS = _phrases("""
    i wanted more than that | i asked for more than that | butterfingers | all fingers and thumbs
    fell flat | a flop | that went pear shaped | all over the place | off target | missed the target
    nowhere near | a far cry from it | a dog's dinner | you made a hash of it | a right mess
    not even on the map
""")
HEDGES_MORE = ("more or less {adj}", "sort of {adj}", "somewhat {adj}", "reasonably {adj}")
# Remarks about the session, the robot and turns: they judge nothing.
SESSION_REMARKS = _phrases("""
    it is {whose} turn now | {whose} turn | the {device} is {state} | is the {device} {state}
    please {look} me | {look} me please | how long have we been {doing} | how many {unit} are left
    how many {unit} have we done
""")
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
TARGET_FRAMES = _phrases("""
    {adj} | {int} {adj} | now it is {adj} | now it's {adj} | it's {adj} now | nice and {adj}
    that is {adj} | perfectly {adj} | yes {adj}
""")
NEGATED_TARGET_FRAMES = _phrases("""
    not {adj} | not {degree} {adj} | it is not {degree} {adj} | that was not {degree} {adj}
    none of that was {adj} | none of it is {adj} | still not {adj} | it's not {adj} yet
    far from {adj}
""")
DEGREES = ("entirely", "completely", "fully", "totally", "really", "exactly", "quite", "very")
TARGET_SLOTS = {"adj": TARGET_STATES, "degree": DEGREES}
# Barely any failure is praise ("it hardly moved"); the affirmed verbs above are criticism.
BARELY = ("barely", "hardly", "scarcely")
BARELY_FRAMES = _phrases("""
    it {barely} {moved} | the {carried} {barely} {moved} | {barely} any {problem}
    there were {barely} any {problem}
""")
CARRIED = ("table", "cup", "top", "tray", "glass", "vase")
MOVED = ("moved", "shook", "tipped", "tilted", "wobbled", "slid", "dipped", "budged", "rocked")
BARELY_SLOTS = {"barely": BARELY, "carried": CARRIED, "moved": MOVED, "problem": PROBLEM_NOUNS}
# Telling the robot not to do a failure again is criticism, unlike "it never tipped".
DONT_FRAMES = _phrases("""
    never {dont} it like that | don't {dont} it like that | do not {dont} it like that
    don't {dont} it again | never {dont} it again | please don't {dont} it
""")
DONT_VERBS = ("tip", "drop", "jerk", "tilt", "rush", "bump", "shake", "yank", "drag")
# Corrections that ask the robot to match the trainer's height: the table is not level.
MATCHING = _phrases("""
    {amount} more {push} on your {side} | meet me {higher} | {keep} your {side} at my height
    {keep} your {side} level with mine | come {updown} to my height
    {keep} your {side} {updown} to mine | match my height | i need {amount} more {push} from you
""")
MATCHING_SLOTS = {
    "amount": ("a bit", "a little", "a touch", "slightly", "much", "a lot", "some"),
    "push": ("lift", "height", "push", "pull", "give"),
    "side": ("side", "end", "corner", "edge"),
    "higher": ("higher", "lower", "halfway", "a bit higher", "a little lower"),
    "keep": ("hold", "keep", "bring", "get", "put"),
    "updown": UPDOWN,
}
RETRY_BETTER = _phrases("""
    do that over but {cmp} | again but {cmp} | once more but {cmp} | try that again {cmp}
    once again from the {start} | do it over from the {start} | go back to the {start} and try again
""")
RETRY_SLOTS = {
    "cmp": ("smoother", "slower", "steadier", "better", "gentler", "more level", "more carefully"),
    "start": ("beginning", "start", "top", "first step"),
}
MORE_POSITIVE_IDIOMS_2 = _phrases("""
    you blew me away | that blew me away | out of this world | top notch | first class | world class
    second to none | what a pro | pure class | you are on a roll | you hit the bullseye | bullseye
    that takes the cake | music to my ears
""")
MORE_NEGATIVE_IDIOMS_2 = _phrases("""
    missed by a mile | off the mark | wide of it | way wide | not up to scratch | below par
    not up to par | out of whack | off kilter | all wrong | that was a botch | you came up short
    that fell short | not good enough | back to the drawing board | you lost it
""")
# The trainer talking about themselves, the room and the session: remarks that judge nothing,
# even with words that judge elsewhere ("cold", "too bright", "better", "down").
PERSONAL_REMARKS = _phrases("""
    i'm {feeling} | i am {feeling} now | my {body} are {bodystate} | the {room}
    my {drink} is getting {temp} | i'm {doing} | let me {doing2} | please wait while i {doing2}
    hold on i'm {doing} | one moment i'm {doing} | this is {unit} {number}
    we are on {unit} {number} | starting {unit} {number} | my name is {name} | i'm {name}
    this is {name} speaking
""")
PERSONAL_SLOTS = {
    "feeling": ("thirsty", "hungry", "tired", "cold", "warm", "back", "here", "coming"),
    "body": ("hands", "arms", "feet", "fingers", "shoulders"),
    "bodystate": ("cold", "sore", "tired", "sweaty", "full", "busy"),
    "room": _phrases("""
        light is too bright | room is too warm | music is too loud | sun is too strong
        heater is too hot | fan is too noisy | room is cold | light is dim | hallway is dark
        kitchen is quiet
    """),
    "drink": ("coffee", "tea", "soup", "water"),
    "temp": ("cold", "warm"),
    "doing": _phrases("""
        putting it down | setting my end down | getting a better grip | changing my grip
        writing this down | taking a note | sneezing | coughing | tying my shoe
        checking the camera
    """),
    "doing2": _phrases("""
        get a better grip | get a firmer hold | write this down | put my end down | take a note
        check the time | find my glasses | answer the phone
    """),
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
NOTHING_HAPPENED = _phrases("""
    not one thing {moved} | not one {item} {fell} | nobody could have done {that} better
    no one could do {that} better | you never let it {base} | you did not let it {base}
    it did not {budge} | it did not {budge} at all
""")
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
TIMING = _phrases("""
    you {acted} {way} before i did | you {acted} {way} after me | you {acted} before i was ready
    you were {way} too {early}
""")
TIMING_SLOTS = {
    "acted": ("lifted", "moved", "turned", "lowered", "went", "stopped"),
    "way": ("way", "much", "long", "well"),
    "early": ("early", "late", "slow", "quick"),
}
# A judgement qualified by a better one: praise when the last word is praise.
QUALIFIED_PRAISE = _phrases("""
    not {top} but {fine} | {fine} but not {top} | not {top} but still {fine}
""")
QUALIFIED_SLOTS = {
    "top": ("perfect", "ideal", "flawless", "brilliant", "amazing"),
    "fine": ("good", "fine", "okay", "decent", "pretty good", "not bad"),
}
EXCLAMATIONS_POSITIVE_2 = ("hurray", "hurrah", "huzzah", "hooray hooray", "yeehaw", "woo hoo")
MORE_NEGATIVE_IDIOMS_3 = _phrases("""
    what a circus | what a shambles | what a farce | what a joke | a total shambles | a proper mess
""")
MORE_POSITIVE_IDIOMS_3 = _phrases("""
    you have outdone yourself | you outdid yourself | that is exactly the {aim} i wanted
    that is just the {aim} i wanted | exactly the right {aim}
""")
AIMS = ("height", "angle", "speed", "level", "pace", "position")
# Questions, requests and greetings during the task: no judgement, whatever their verbs.
TASK_QUESTIONS = _phrases("""
    where should we {carry} it | where do we {carry} it | are you {holding} it
    are you still {holding} it | tell me if it is {state} | let me know if it is {state}
    we will need to {tilt} it {when} later | let us {carry} it {where} | good {daytime}
    good {daytime} robot | hello {whom} | hi {whom} | give me a moment to {pause}
    give me a minute to {pause}
""")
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
