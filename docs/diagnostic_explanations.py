"""The explanations that docs/diagnostics.md gives of each diagnostic code, beside the
golden example that docs/gen_diagnostics.py shows for it: one entry per code in
compiler/diagnostics.py's CODES (the generator refuses to run when one is missing).
"""

#: code -> (example case, or None for the first case named after the code; explanation).
EXPLANATIONS: dict[str, tuple[str | None, str]] = {
    # ---- M00xx files
    "M0001": ("files/m0001_latin1_comment", """
The file's bytes are not valid UTF-8 text, or the file contains NUL bytes. A `.mech` file is
plain UTF-8, and mechc refuses to guess another encoding. The usual causes are an editor that
saved the file in a legacy encoding (Latin-1 or Windows-1252, where an accented letter in a
comment, like `ü`, is a single byte), an editor that saved it as "Unicode" (UTF-16, which starts
with the bytes `0xff 0xfe`), or a file that is not text at all or was padded with NUL bytes when
a program crashed while saving it. The caret points at the first byte that is not UTF-8. To fix
it, save the file again as UTF-8 (most editors have a "save with encoding" command)."""),
    "M0002": ("files/m0002_only_comments", """
The file holds nothing but blank lines and comments, so there is nothing to check. This happens
with a placeholder file that was never filled in, a copy that was cut short, or the wrong file
name on the command line. Write at least one `mechanism NAME { ... }` in it (a file of shared
`param`s is fine too, see M0006), or remove the file."""),
    "M0003": ("files/m0003_file_too_large", """
The file is larger than mechc reads (`MAX_FILE_BYTES`, @MAX_FILE@). No hand-written mechanism
comes anywhere near that size, so this almost always means the wrong file (a log, an export
from a CAD package or a data file with a `.mech` name) or a large table pasted into a
mechanism. mechc refuses the file without reading it. Check the path; keep data tables out
of mechanism files, and split a large library into several files that import each other."""),
    "M0004": ("files/m0004_permission_denied", """
The operating system refused to let mechc read the file; the message ends with its reason (for
example `Permission denied`; a folder, a pipe or a device is M0008). Check the path, and that
your user may read the file (`ls -l`, `chmod u+r FILE`)."""),
    "M0005": ("files/m0005_nested_parentheses", """
An expression nests brackets, or operators, more than @MAX_NESTING@ levels deep
(`MAX_NESTING`). A hand-written mechanism never comes close; this usually means text produced
by a script that went wrong. mechc stops at the first place that is too deep instead of
risking running out of stack. Simplify the expression, or split it into several `param`s."""),
    "M0006": (None, """
A warning: the file is valid but defines no mechanism. That is exactly right for a file of
shared `param`s that other files import, and then there is nothing to do; the warning only says
that checking this file on its own checks nothing that could be simulated. Check the file that
imports it instead, or add a `mechanism NAME { ... }`. The exit status stays 0."""),
    "M0007": ("files/m0007_import_etc_passwd", """
An `import` was refused, and nothing of the file it names was read or shown. Imports may read
only `.mech` files below the roots (the folder of each file named on the command line, each
folder checked, every `--root DIR` and the folders of `MECHC_PATH`; from Python, `root=`) and
the standard library (`std/...`). The message says why: the path leaves the roots (an absolute
path such as `/etc/passwd`, or `..` climbing out), it goes through a symbolic link to a place
outside them (links are resolved before the check), `std/..` leaves the standard library, or
the file is not a `.mech` file. This keeps a file from someone else from making mechc print
another file (its lines would appear in syntax errors) in CI or in a service. Move the file
into the project, or allow its folder with `--root DIR`."""),
    "M0008": ("files/m0008_named_pipe", """
A folder, a named pipe (FIFO), a socket or a device (`/dev/zero`, a terminal) was given where
mechc expects a file: on the command line of `run`, `plan`, `graph`, `animate` or `check`, or
in an `import`. mechc refuses it at once, before opening it, since reading it could wait for
ever (a pipe nothing writes to) or never end (`/dev/zero`). `/dev/stdin` is read when standard
input is a file (`mechc check /dev/stdin < lib.mech`) and refused when it is a pipe. Name a
`.mech` file; `mechc check` takes a folder and checks every `.mech` file below it."""),
    # ---- M01xx syntax
    "M0101": ("syntax/m0101_missing_comma", """
The parser met a token that cannot stand at this place. The message says what was expected and
after what; a `-` label marks a bracket that is still open, and the help shows the form of the
statement. Common causes are a missing `,` between the points of a list, a `(` or `[` not
closed before the end of the line, one `)` too many, a misspelt statement keyword, and a drive
schedule written without its `{ }`. mechc reports each syntax error and then looks for more on
the following lines."""),
    "M0102": ("syntax/m0102_degree_sign", """
A character that starts no token of the language. These are mostly typographic characters
copied from a word processor, a PDF or a web page: the degree sign `°` (write `90 deg`), the
minus sign `−` or the dash `–` (write `-`), curly quotes `“ ”` (write `"`). The same code is
used for a quoted file name whose closing `"` is missing on its line."""),
    "M0103": ("syntax/m0103_missing_closing_brace", """
The file ends in the middle of a statement or block: a mechanism's closing `}` is missing, a
bracket is still open, or the file was cut off. The label shows where the file ends, and a `-`
label the bracket that is still open. Add what is missing; if the file was truncated, restore it
from a copy."""),
    "M0104": (None, """
A number is followed by a word that is not a unit. Units are read only right after a number
(`20 mm`, `60 rpm`, `360 deg/s`), they are written in lower case, and compound units have no
spaces around `/`. The note lists every unit, and the help suggests the closest one. A compound
unit written with spaces (`360 deg / s`) gets the help to write it together (`360 deg/s`), and
a unit that mechc spells another way (`60 rev/min`) gets its spelling (`60 rpm`). A word after
a number that is meant as something else needs an operator between them (`2 * r`)."""),
    # ---- M02xx names
    "M0201": ("names/m0201_unknown_point", """
A name that no declaration in scope defines. Usually it is a typo, and the help suggests the
closest name that is defined. Other causes: a name that lives in another mechanism (each
mechanism has its own scope; only file-level `param`s and imports are shared), a name that an
import should have brought in but the import failed (fix M0205 or M0207 first), and a unit
separated from its number (`360 deg / s` reads `s` as a name: write `360 deg/s`)."""),
    "M0202": (None, """
Two declarations with the same name in one scope. Within a mechanism, points, links, wheels,
slots, drives and params share one set of names; at the top of a file, `param`s, mechanisms and
everything imported share another. The usual cause is a line copied and not renamed. The
message points at the second declaration and marks the first; rename one of them."""),
    "M0203": ("names/m0203_keyword_as_name", """
A reserved word or a predefined value is used as a name. The reserved words are the words that
begin a statement (`mechanism`, `param`, `ground`, `joint`, `point`, `link`, `wheel`, `slot`,
`prismatic`, `mesh`, `belt`, `drive`, `trace`, `simulate`, `units`, `use`, `import`); the
predefined values are `pi`, the time `t` and `initial`. Every other word of the language
(`left`, `open`, `length`, `center`, `speed` ...) and every function name (`dist`, `max` ...)
may be a name: it is a keyword only where the grammar expects one. Rename the declaration, for
example `guide_slot`."""),
    "M0204": ("names/m0204_link_as_point", """
The name exists, but it names the wrong kind of thing for its place: a link where a point is
expected (in a link's list, a drive, a slot or `trace`), a drive or a link used as a value in
an expression, a point where a body is expected. The `-` label shows where the name is
declared. Use a name of the kind the statement needs, for example the link's pin rather than
the link."""),
    "M0205": ("names/m0205_import_not_found", """
An `import "PATH"` names a file that does not exist. Paths are relative to the importing file,
not to the current folder, and `std/...` names the standard library that comes with mechc. The
help suggests a file of a similar name in the same folder. Everything the file should have
brought in is missing too, so names from it are also reported as unknown (M0201)."""),
    "M0206": (None, """
Files import each other in a cycle (`a.mech` imports `b.mech`, which imports `a.mech`). The
error is reported at the import that closes the cycle, with the whole chain in the message, and
the import that started it fails as well (M0207). Move what both files need into a third file
that each of them imports."""),
    "M0207": (None, """
An imported file has errors of its own. They are reported in that file (after this one), and
this error marks the import. Nothing is imported from a file with errors, so the names it
defines are unknown in the importing file too. Fix the errors in the imported file first."""),
    "M0208": ("names/m0208_time_in_sketch", """
The time `t`, or `initial`, is used outside a drive schedule. Positions and `param`s describe
the sketch, one fixed pose, so they cannot depend on time; the motion comes only from the
drives. `initial` is a drive's value in the sketched pose and is known only inside that drive.
Move the time dependence into the drive: `drive d rotary at O from ground to A { angle =
initial + 30 deg * sin(360 deg/s * t) }`."""),
    "M0209": ("names/m0209_circular_params", """
A `param` or a point whose value depends on itself, directly or through other definitions. The
note shows the cycle (`frame` → `coupler` → `frame`), and `-` labels mark the other members.
Give one of them a value that does not refer back, for example a number."""),
    "M0210": ("names/m0210_units_twice", """
A setting that can be given once is given twice: `units` in one mechanism, `simulate`, a
`duration` or `steps` inside `simulate`, or `on` or `carries` on one wheel. Only one value could
count, and mechc does not guess which one you meant. Keep one of them. The same code, as a
warning, marks a file that imports the same file twice (by its resolved path): the second
import is ignored, so remove it."""),
    "M0211": ("names/m0211_unknown_function", """
A call to a function that does not exist. The functions are `sin cos tan asin acos atan atan2
sqrt abs min max exp log clamp interp smoothstep polar rotate dist` (and the shapes `circle` and
`line` inside `intersect`). The help suggests the closest one. Powers are written with `^`
(`x^2`), not with a function."""),
    "M0212": ("names/m0212_polar_one_argument", """
A function is called with the wrong number of arguments, or the two tables of `interp` do not
have the same number of entries (or one is empty). The help shows how the function is called,
for example `polar(r, angle)`."""),
    "M0213": (None, """
An attribute other than `.x` or `.y`. Points and vectors have exactly these two, in lower case.
For a distance use `dist(P, Q)`; for an angle, `atan2(v.y, v.x)`."""),
    "M0214": ("names/m0214_angle_unit", """
`units` names something that is not a length unit. It sets the length unit of bare numbers and
of the output, so it takes `mm`, `cm`, `m` or `inch`. Angles, times and speeds always carry
their own unit where they are written (`90 deg`, `2 s`, `60 rpm`)."""),
    "M0215": ("names/m0215_part_uses_itself", """
A mechanism is used as a part inside itself, directly or through other parts (`inner` uses
`outer`, which uses `inner`). The copy would never end. Move what both need into a third
mechanism that each of them uses."""),
    "M0216": ("names/m0216_ground_port_on_moving_point", """
A `use` argument the part cannot take. An argument sets one of the params declared inside the
part's `mechanism { ... }` (a file-level param belongs to the whole file and cannot differ
between uses), or binds one of the part's points to a point of the outer mechanism: a point
is bound by name (`A = A`, `A = leg.B`), not set to a value (move a part with `at` and
`rotate`), and a part's ground point can only be bound to a ground point, since the part's
ground is the outer mechanism's ground."""),
    "M0217": ("names/m0217_port_stretches_the_part", """
A warning: the points a `use` binds make a link of the part longer or shorter than the part's
own sketch has it with the use's params. A bound point takes the outer point's place and the
part is computed from there, so its params no longer describe it (a crank-rocker whose
`crank_length` says 18 mm but whose crank pin is bound 25 mm from the pivot). Set the params
to fit the points, or bind points that fit the part. Points that only turn the part (a leg
hung on another pin of the same crank) keep every length and draw no warning."""),
    "M0220": ("names/m0220_unknown_param_setting", """
`--param NAME=VALUE` (on `check`, `run`, `plan`, `animate` or `graph`) names a param that the
mechanism does not have. NAME is a `param` of the mechanism being run (the one `--mechanism`
names, else the last one of the file that no other mechanism uses), a file-level `param` of its
file, or `USE.NAME`, a param of the part a `use` statement brings in. The note lists the params
there are, and the help suggests the closest name. Nothing is compiled with a setting that went
nowhere: fix the name (it is spelt as in the file), or declare the param in the mechanism.
Params of an imported file are set in that file."""),
    "M0221": ("names/m0221_param_setting_with_range", """
The value of a `--param NAME=VALUE` is not one value: it holds a range (`in 10 mm .. 40 mm`:
the range is the file's and stays as it is, and the new value is checked against it), or more
than one statement. VALUE is one expression of the language, with its unit (`25mm`,
`"25 mm"`, `30deg`, `2*3`, `sqrt(2) * 10 mm`); quote it when it holds spaces. A value that does
not parse is reported with the syntax codes of a file (M01xx), pointing into the command
line."""),
    "M0222": ("names/m0222_param_set_twice", """
A warning: the same param is set twice on one command line (`--param crank=20mm --param
crank=25mm`). The last one counts, as with most command-line options (a script may add its own
settings after a default), and the warning shows both. Give each param once to silence it."""),
    # ---- M03xx rigidity
    "M0301": ("rigidity/m0301_no_drive", """
The mechanism can still move once its drives are applied: it has more degrees of freedom than
drives ("1 free motion remains after the drive", reported on the last drive), or no drive at
all ("the mechanism has no drive", reported on the mechanism). A simulation needs every motion
driven. The label gives the degrees of freedom, the `-` labels mark the links that can still
move, the note names the points they move, and the help gives a drive statement that would
take up a free motion (with several free motions, how many drives to add). Add the drive, or a
link that braces the free part. The pebble game counts which points are joined, not the
dimensions (see docs/language.md, "Degrees of freedom")."""),
    "M0302": (None, """
A link adds no constraint: the points it joins are already held rigid by other declarations,
named in the message. A slot, a prismatic, a mesh or a belt can be redundant in the same way.
The constraint repeats what is already fixed, and mechc asks for constraints that do not repeat
each other: the solver places each point from independent ones, and a repeated one could only
agree with them or make the mechanism impossible to assemble. The summary line then shows
Grübler–Kutzbach's count beside the DOF, because that count subtracts the redundant link as if
it constrained something. The note says that the count is generic: a special shape (equal or
parallel links) may really move, but it still has to be modelled without the repetition.
Remove the link, or free a joint in the part it braces."""),
    "M0303": (None, """
A drive on a structure that cannot move: without the drive, the mechanism already has no degree
of freedom (too many links, or a brace that turns the linkage into a truss). The notes name what
holds it rigid and, when counting the drive first makes one link redundant, that link ("with
the drive turning, link `brace` is one link too many"), which the help then proposes to
remove. A parallelogram with a third equal, parallel bar lands here too: it really moves, but
only because of its special shape, and the count is generic. Remove the link that makes the
structure rigid, or the drive."""),
    "M0304": (None, """
More drives than degrees of freedom: the earlier drives already fix the motion, and this one
would fight them. Drives are counted in declaration order, so the error is on the first drive
too many; the message gives the degrees of freedom and the number of drives, and the note the
points that the earlier drives already fix. Remove the drive, or free another motion for it to
drive."""),
    "M0305": (None, """
A group of points and links that is not connected to ground: nothing holds it, so it can drift
and turn as a whole. The caret marks the group's first point, the `-` labels the links that
float, and the note names the group. Usually a joint name is misspelt, or a copy of a joint was
declared where the joint itself was meant, so that two links that should share a pin do not.
Join the group to the rest with a shared joint, or pivot it on a `ground` point. A mechanism
with no `ground` point at all is a building block instead (M0308). When the floating group
came in with a `use` (a groundless dyad used without binding its ends), the error is on the
use: the message names the ports that nothing holds, and the help shows them bound."""),
    "M0306": (None, """
A warning: a part of the mechanism, or the whole of it, cannot move at all. A mechanism without
drives and without any free motion is a structure ("`bracket` cannot move: it is a rigid
structure", with Grübler–Kutzbach's count in a note); in a mechanism that does move, the links
held rigid with the ground are named ("`lower` and `upper` cannot move: they are held rigid
with the ground"), which often comes with M0307. That is correct for a structure, and then
there is nothing to do: the exit status stays 0. If the part should move, free one of its
joints (a link fewer, or a slot instead of a pivot)."""),
    "M0307": (None, """
A drive between two bodies that are already held rigid together, while the rest of the
mechanism can move: there is nothing for this drive to turn. The message names the two bodies
and the note what holds them rigid; the bodies usually get the warning M0306 as well. Move the
drive to a joint between bodies that can move relative to each other, or free a joint of the
rigid part."""),
    "M0308": (None, """
A note, not a problem: the mechanism has no ground point of its own, so it is a building
block, such as a dyad whose two ends are bound by the mechanism that uses it. As a whole it
floats: the first note gives its degrees of freedom, 3 of which move it about the plane; the
second names a set of ports, points a user would bind (`use d = dyad(A = A, C = O4)`), and
what is left once they are held. The block is judged where it is used: there, the merged
mechanism gets the usual checks, and a use that leaves it floating is M0305 on the use. The
exit status stays 0, and a library of building blocks checks clean. The note is not shown
when a mechanism checked with it uses it (the summary line says "used by")."""),
    "M0309": ("rigidity/m0309_run_building_block", """
`mechc run`, `plan` or `animate` (or the API's `Mechanism.simulate` and `plan`) was asked to
move a building block on its own: a mechanism with no ground point (M0308), which has nothing
to move against. Nothing is written. Run a mechanism that uses it, binding its ports
(`--mechanism` chooses it when the file has several), or add `ground` points to it if it
is meant to run alone."""),
    # ---- M04xx expressions and units
    "M0401": ("units/m0401_length_plus_angle", """
Quantities of different kinds combined where they must be alike: in a sum or difference, in
`min`, `max`, `clamp` or `atan2`, or in a table of `interp`. The `-` labels give the kind of
each side (a length, an angle, a time). Check the formula; a time becomes an angle through a
speed (`360 deg/s * t`), and a plain number next to an angle needs a unit. The help names
both operands as you wrote them and rewrites the combination so that they agree: a literal
given the other side's unit (`20 mm + 90 mm`, or `20 deg + 90 deg`), a time or a speed brought
to the other's kind (`initial + 360 deg/s * t`, `initial + 60 rpm * t`)."""),
    "M0402": ("units/m0402_bare_angle", """
A number without a unit where an angle, a time or a speed is expected. Only lengths may be
written bare (they are in the mechanism's `units`); everything else says its unit, because a
bare `90` could be degrees or radians. The help shows a number in both units: a whole number
(or one beyond a full turn) is read as degrees and a fraction within a turn as radians, so `90`
gets "write `90 deg` or `1.5708 rad`" and `0.5` "write `28.6479 deg` or `0.5 rad`". A speed is
shown as the same speed in two units (`speed 60`: "write `60 rpm` or `360 deg/s`"). When the
plain number is an expression,
the help rewrites it with the unit on the literal that scales it: `initial + 40 * sin(x)` gets
"write `40 deg * sin(x)`"; with no such literal the unit is a factor (`pi/2 * 1 rad`)."""),
    "M0403": ("units/m0403_angle_as_radius", """
A value whose unit is of the wrong kind for its place: an angle as a circle's radius, a length
given to `sin`, a speed where an angle is expected, an exponent with a unit. The label gives
the kind that was found, the message the kind that is needed, and the help rewrites your
expression into the needed kind: a literal with the right unit (`70 deg` → `70 mm`), a time
divided out (`sin(2 * t)` → `sin(2 * t / 1 s)`), `sqrt(side)` of a length as
`sqrt(side * 1 mm)` or `sqrt(side / 1 mm)`. `sin`, `cos` and `tan` take a plain number too
(radians, see M0415)."""),
    "M0404": ("units/m0404_sqrt_of_negative", """
An operation with no real, finite result: a division by zero, the square root of a negative
number, the logarithm of a number that is not positive, `asin` or `acos` outside -1 .. 1, or a
result too large to represent. In a sketch it usually means that the dimensions describe a
shape that cannot exist. Check the formula and the values it uses."""),
    "M0405": ("units/m0405_circles_do_not_meet", """
An `intersect` whose circles, or circle and line, do not meet in the sketch: the links are too
short to reach each other, or one circle lies inside the other. The notes give both circles,
how far apart their centers are and by how much they miss; the help says how much to lengthen
or move. Check the dimensions, and that each circle is drawn around the intended center."""),
    "M0406": ("units/m0406_param_out_of_range", """
A `param` whose value lies outside its declared range `in LOW .. HIGH`, or a range whose low
end is above its high end. The range is what sampling draws from, so the sketched value must lie
in it. Change the value, widen the range, or write the smaller end first."""),
    "M0407": (None, """
A whole number is expected, but the value has a fraction: `steps` in `simulate`, or a gear's
`teeth`. The help shows the nearest whole number."""),
    "M0408": ("units/m0408_number_as_point", """
A vector where a single number is expected, or the reverse: a point's position given as one
number, a point used as a radius, a number added to a vector, a list outside `interp`. Positions
are vectors `(x, y)` or point names; take one component with `.x` or `.y`, or a distance with
`dist(P, Q)`."""),
    "M0409": (None, """
A value that must be constant depends on the time `t`: a drive's `speed` (a constant rate), a
vector, a radius or another part of the sketch. To make a drive change its rate over time,
write its law instead: `angle = initial + ...`, `offset = ...` or `length = ...`."""),
    "M0410": ("units/m0410_length_on_rotary", """
A schedule that does not fit its drive: a rotary drive sets an `angle =`, a linear drive on a
slot or prismatic an `offset =`, and a linear drive between two points a `length =`. Any drive
also takes `speed ...`. Use the schedule of the drive's kind."""),
    "M0411": ("units/m0411_missing_pick", """
An intersection without a usable pick. Two circles meet in two points, so `intersect` needs
`left`, `right` (of the line from the first center to the second) or `near (x, y)`; a circle
and a line need `near`. The note gives both solutions so that you can choose. The same code is
used for `circle(...)` or `line(...)` outside `intersect`, and for something other than a shape
inside it. Two lines meet in one point, so a pick for them is not needed: that is a warning
("the pick is ignored"), and the help says to remove it."""),
    "M0412": ("units/m0412_same_circle", """
An intersection with infinitely many solutions: the same circle twice, the same line twice, or
a line through two points at the same place. Usually one of the centers or points is the wrong
name. Give the shapes distinct centers or points."""),
    "M0413": (None, """
A drive schedule nested deeper than mechc evaluates (4000 operations). Each chain of `+` or
`*` may have up to 2000 terms (`M0005`), but chains inside each other's brackets add up, and
the runtime and the plan's JSON walk the law as one tree. Such laws come from scripts: fold the
constant parts into `param`s, or write the law with fewer, larger terms."""),
    "M0414": (None, """
An intersection that double precision cannot place: the two circles' centers are closer
together than 10⁻⁹ of the circles' size, so where they cross depends on digits a floating-point
number does not keep. (Exactly the same circle twice is `M0412`.) Usually a center or a radius
is wrong by orders of magnitude; move the centers apart or give the circles sizes closer to the
distance between their centers."""),
    "M0415": ("units/m0415_sin_of_bare_number", """
A warning: `sin`, `cos` or `tan` of a bare number, such as `sin(30)`. As in SI and every math
library, mechc reads a plain number given to them as radians (that is what makes
`sin(2 * pi * t / 2 s)` the usual oscillation), so `sin(30)` is the sine of 30 radians, about
1719 degrees, not of 30 degrees. A literal written without a unit is nearly always meant in
degrees, so mechc says how it read it. Write `sin(30 deg)` for degrees, or `sin(30 rad)` to say
radians and silence the warning. A plain number computed from names (`sin(2 * pi * t / 2 s)`,
`sin(x)` with a plain `param x`) is read as radians without a warning, and so is `sin(0)`."""),
    # ---- M05xx the model
    "M0501": (None, """
A declared point that belongs to no body: no link lists it, no wheel carries it, and it is not
a `ground` point. A slot that carries a point does not hold it by itself. Add the point to the
link it belongs to, or remove it."""),
    "M0502": (None, """
A tracer `point` is listed in more than one body. A `point` rides on exactly one body and
traces its path; a point that joins bodies is a `joint`. Declare it with `joint`, or remove it
from all bodies but one."""),
    "M0503": (None, """
A link with fewer than two points. A link is a rigid body through two or more points; often a
ground pivot was left out of the list. List all of the link's points."""),
    "M0504": (None, """
A link whose points are all ground points. The ground points already form one rigid body (the
frame), so the link adds nothing. Remove the link, or declare its moving points with `joint`."""),
    "M0505": (None, """
A point listed twice in the same body (a link's list or a wheel's `carries`), for instance when
the outline of a plate is closed by repeating its first corner. List each point once."""),
    "M0506": (None, """
The two end points of a slot or prismatic are at the same place in the sketch, so they give no
direction to slide along. Move one of them."""),
    "M0507": (None, """
A slot or prismatic runs between points that are not points of the body it is on (`on BODY`).
The two ends fix the slot's line on that body, so they must belong to it; on `ground` they must
be `ground` points. Name two points of the body, or add the point to it."""),
    "M0508": (None, """
A slot carries a point of its own body. The carried point is the pin of another body that
slides in the slot; a point of the slotted body cannot slide on itself. Carry the other body's
pin."""),
    "M0509": (None, """
The point a slot or prismatic carries is not on the slot's line in the sketch. The sketch is
the starting pose, so the pin must start in the slot. Place the point on the line, for example
with `intersect(circle(...), line(P, Q), near ...)`."""),
    "M0510": (None, """
A prismatic's point after `at` is not a point of the block body that slides. That point is
where the block meets the guide line, so it must belong to the block. Add it to the block, or
name a point of the block."""),
    "M0511": (None, """
A prismatic whose block is the guide body itself: a body cannot slide along itself. Name the
sliding body after `carries`, and the guide body after `on`."""),
    "M0512": ("model/m0512_drive_at_moving_joint", """
A drive's points are not held by the bodies it needs. `rotary at J from ground` needs `J` to be
a ground point; `rotary at J from I to K` needs one body through `J` and `I` (the reference) and
another through `J` and `K` (the driven body). Usually the drive names the wrong joint: a motor
sits at a pivot between two bodies."""),
    "M0513": ("model/m0513_drive_on_one_body", """
A drive between a body and itself: both rays of a rotary drive lie on the same body, or a
linear drive runs between two points of one rigid body (or between a point and itself). Such a
drive can never move. Put the drive between two bodies joined at its joint."""),
    "M0514": (None, """
A `mesh` or `belt` names the same wheel twice. Name the two different wheels it joins."""),
    "M0515": ("model/m0515_wheels_not_touching", """
Meshing wheels whose centers are not the right distance apart in the sketch: `r1 + r2` for an
external mesh, `|r1 - r2|` for an internal one (a gear's radius is `module * teeth / 2`). The
message gives both numbers and the help what to move. Move a center, or change the sizes."""),
    "M0516": (None, """
A wheel without `on` is a new body that pivots about its center, so the center must also belong
to another body or be a ground point. Declare the center with `ground`, add it to a link, or
fix the wheel to a body with `on`."""),
    "M0517": (None, """
A wheel `on BODY` turns with that body, so its center must be a point of that body. Add the
center to the body, or drop `on` so that the wheel pivots on its own."""),
    "M0518": (None, """
A wheel's radius, tooth count or module is not positive. Give a positive `radius`, or a
positive `teeth` and `module`."""),
    "M0519": (None, """
An internal mesh of two wheels of the same size. An internal mesh puts a smaller pinion inside
a larger ring; with equal sizes the two would coincide. Make the ring larger, or use an external
mesh."""),
    "M0520": (None, """
Belt pulleys too close for the belt: for an open belt the centers must be more than `|r1 - r2|`
apart, for a crossed belt more than `r1 + r2`, or the belt cannot wrap both. Move the pulleys
apart or make them smaller."""),
    "M0521": (None, """
`steps` in `simulate` is less than 1; a simulation needs at least one sample. Write for example
`steps 360`."""),
    "M0522": (None, """
`duration` in `simulate` is zero or negative. A simulation runs forward over a positive time;
to run a motion backwards, use a negative speed. Write for example `duration 1 s`."""),
    "M0523": (None, """
Two wheels fixed to the same body turn together, so they cannot roll on each other. Usually the
mesh names the wrong wheel (a compound gear meshes each of its gears with another wheel), or
one of the wheels should pivot on its own (drop its `on`)."""),
    "M0524": (None, """
The same two wheels are paired twice, by two `mesh` or `belt` statements (in either order).
Remove one of them."""),
    "M0525": (None, """
Two drives on the same motion: the same joint between the same two bodies, or the same slot.
One motion takes one drive; remove one of them."""),
    "M0526": (None, """
Two gears in a `mesh` with different modules. Teeth mesh only with teeth of the same size, and
the module is that size (a gear's pitch radius is `module × teeth / 2`), so two meshing gears
need one module, even when their centers happen to be the right distance apart. Both
declarations are shown. A wheel given by its `radius` is a friction wheel and meshes with any
size."""),
    "M0527": (None, """
A rotary drive that names the same point twice: `at J from R to P` measures the angle at the
joint `J` between the ray to `R` (or the ground) and the ray to `P`, so `J`, `R` and `P` must be
three different points. `to J` or `from J` gives a ray with no direction, and `from P to P`
gives the same ray twice. Usually one of the names is a typo for the driven point."""),
    "M0528": (None, """
A sketch that double precision cannot resolve: its size (the largest coordinate or radius) is
beyond 10¹⁰⁰ or below 10⁻¹⁰⁰ of the length unit, where the solvers' squares of lengths
overflow or underflow, or it is less than 10⁻⁹ of its distance from the origin across, so its
points differ only in the last digits of their coordinates. Between these limits mechc plans
and solves a mechanism the same way whatever its size. Choose a length unit that gives the
mechanism a size nearer 1, and place it near the origin. A batch design with such a sketch is
marked not valid, with this reason."""),
    # ---- M06xx simulation
    "M0601": (None, """
At some sample of the schedule a joint cannot be placed: the two links that meet there cannot
reach each other, or a link cannot reach the line of its slot. `mechc check` runs each
mechanism's own schedule (its `simulate`, or one second in 360 steps), so a linkage that locks
up is found before anything is run. The message gives the time and the sample, the links and
how far apart the points they must reach are; the notes say how much is missing, where the
drives are, and the last sample that assembled. Usually the linkage is not Grashof, so its
crank cannot turn all the way round: lengthen a link as the help says, or keep the drive within
the range the mechanism reaches (a law such as `angle = initial + 30 deg * sin(360 deg/s * t)`
instead of a `speed`)."""),
    "M0602": (None, """
At some sample of the schedule a group of bodies that mechc solves together (a numeric block,
as in a class-III triad) has no position that satisfies all of its constraints. The message
names the points and the bodies of the group; the notes give the drive values there and the
last sample that assembled. A link or a slot is too short for this drive position: check the
dimensions, or keep the drive within the range the mechanism reaches."""),
    "M0603": (None, """
A warning: during the schedule, the point that a slot or prismatic carries runs past one of the
slot's ends. The simulation treats the slot's line as endless, so the positions are still
computed. The message gives the first time it happens, the label how far past the end the point
is then, and the note at how many samples it is past an end. If the real part is that long,
move the end point; otherwise shorten the stroke. The exit status stays 0."""),
    "M0606": (None, """
A drive's schedule has no value at some sample: a function in it left its domain (`asin` or
`acos` of a number beyond ±1, `sqrt` or `log` of a negative number, a division by zero), or a
part of it overflowed (went past the largest double, about 1.8·10³⁰⁸: `exp` of more than 709,
a power or a product of huge numbers; the message then says "overflows" and names the part),
so nothing can be placed there. `mechc check` and `mechc run` name the drive and the first
time; with `--allow-partial` those samples are written as not valid, and in a batch of designs
the message names the design. Keep the schedule defined and in range over the whole duration,
for example with `clamp(x, -1, 1)` inside `asin`, or smaller factors inside `exp`."""),
    "M0607": (None, """
A group of bodies that mechc solves together (a numeric block) reaches a singular position
during the schedule: its links line up, and there the assembly it has followed from the sketch
meets another one (a change point, as a parallelogram's, where it can go on as a parallelogram
or fold into an antiparallelogram), or it cannot move on at all (a dead point). mechc follows a
block's assembly from sample to sample and checks every sample (the sign and the size of the
Jacobian's determinant, and the agreement with the motion predicted from the sample before);
where a sample fails that check, it is reached again in finer steps, down to a thousandth of a
sample. When even those cannot pass without crossing the singular position, which assembly the
mechanism takes after it cannot be decided, and mechc stops there rather than switch: the
message names the time, the bodies, the two links that line up and the joint where they do, and
the drive's value there. The way from the sketch to the first sample is followed the same way
(a schedule may start far from the sketch), and a singular position on it is reported at
sample 0, "on the way from the sketch". Change a dimension so that the links do not line up
(make a parallelogram's opposite sides unequal), or keep the drive short of that position.
With `--allow-partial` the samples from there on are written as not valid."""),
    "M0608": (None, """
A numeric block cannot be solved in double precision: positions are numbers of about 16
significant digits, so a mechanism a few micrometres across drawn a kilometre from the origin
(in mm) cannot be placed to better than a small fraction of its own size, and one smaller than
10⁻¹⁵⁰ or larger than 10¹⁵⁰ of its unit has squares that underflow or overflow. Every tolerance
of the runtime is relative to the mechanism's size, so any sketch between those bounds, and
within 10⁸ of its size from the origin, is solved alike. Draw the sketch in a length unit near
its size and near the origin. In a batch of designs the message names the design."""),
    "M0605": (None, """
A rolling relation is followed on unwrapped angles, so a wheel must not turn by half a revolution
or more between two samples: such a turn cannot be told from its opposite. mechc stops when a
wheel turns more than a quarter of a revolution between samples, says which wheel and by how
much, and suggests a number of samples that keeps every step below an eighth of a turn. Raise
`steps` in the file's `simulate { ... }` or pass `--steps`."""),
    "M0609": (None, """
A rotary drive's schedule reaches an angle so large that a double cannot place the drive: an
angle is a number of about 16 significant digits, so at 10¹⁰ rad (over a billion turns) the
nearest representable angles are about 2·10⁻⁶ rad apart, and at 10²⁰ rad they are thousands of
turns apart; where the crank points is then rounding, not the schedule. mechc refuses the
samples beyond 2³² rad (where that spacing passes 10⁻⁶ rad) instead of drawing the mechanism at
a meaningless angle, and names the drive, the time and the angle. Keep the angle small: a
slower speed, a shorter duration, or a periodic schedule (`initial + 30 deg * sin(...)`)."""),
    "M0610": (None, """
A run holds every sample in memory: each point's position, each drive's value and each wheel's
angle at every sample (and, for a batch of designs, at every sample of every design), plus the
runtime's working arrays. Before it allocates anything, mechc estimates that size and compares
it with the memory the machine has available (MemAvailable, or a container's limit); a run that
would not fit is refused, with the estimate by kind of array, instead of dying with a
`MemoryError` or being killed by the system. `--allow-partial` does not help, since it keeps
every sample. Use fewer `steps` (the help says about how many fit), split the duration into
several runs, or simulate fewer designs at once; the coming `mechc sample` dataset command
streams samples to disk instead of holding them. The Python API raises `RunTooLarge` (a
`MechcError` and a `MemoryError`) with the same diagnostic."""),
    "M0611": (None, """
A run begins where the drives' schedules are at t = 0, which need not be the sketch: mechc
moves the mechanism there from the sketch first, in steps of at most 5° of each rotary drive
(as many steps as the run has samples, at most), so that the bodies and gears that turn with
the drive are counted with their whole turns and numeric blocks keep their assembly. A
schedule that starts so many turns from the sketch that those steps would be more than a
quarter turn each cannot be followed; mechc refuses it rather than guess the turns. Start the
schedule near the sketch (`angle = initial + ...`), or take more samples."""),
    "M0620": (None, """
A warning of `mechc run --derivatives` (and `simulate(derivatives=True)`, in `Result.warnings`):
at some samples that assembled, a velocity or an acceleration is not a finite number. Either a
drive's schedule has no derivative there (`sqrt(t)` at t = 0, `abs` and `interp` corners are
fine: they have one-sided slopes), or the mechanism passes a singular pose: a dyad whose two
links are in line (the circles touch), a slot turned tangent to its pin's circle, a numeric
block whose Jacobian is singular. At such a pose the velocity of the joint is unbounded, so the
file holds inf or NaN there rather than a finite guess. The message names the first sample,
the points and bodies affected and, for a schedule, the drive. Keep the schedule away from the
pose (or use a schedule with a derivative there); the positions are not affected and the exit
status stays 0."""),
    "M0612": (None, """
A warning of `mechc check`: at some sample of the file's own schedule a dyad (two links joined
at a point, solved in closed form) is nearly straight or nearly folded: the angle at the solved
point between its two links comes within 5° of 0° or 180° (there the joint's position is about
11 times as sensitive to its inputs as at a right angle). There the joint's position is
ill-conditioned (a small change of the input moves it far; at 0° or 180° exactly the dyad is at
a dead point and the branch may flip), and a linkage that runs there transmits force badly: the
textbook rule is a transmission angle of at least 40° (Norton, *Design of Machinery*, §3.3).
The message gives the first time, the bodies and the smallest angle. Change the link lengths so
that the dyad stays further from straight, or accept it if the mechanism is meant to pass
there (a toggle clamp)."""),
    "M0613": (None, """
A warning of `mechc check`: at some sample a numeric block's Jacobian (the derivative of its
equations with respect to its bodies' poses) is nearly singular: its condition number grows
to more than 1/sin 5° ≈ 11.5 times its best over the run (the dyads' 5°), or above 10⁸. The
bodies of the block are close to a singular pose (a change point, a dead point of the group),
where the positions are ill-conditioned and the branch may change. The message gives
the first time and the bodies. Check the dimensions near that pose."""),
    "M0614": (None, """
A measure needs a time derivative of the positions beyond the acceleration: `rate` of an
acceleration (`rate(B.ax)`), `rate` of `rate` of a velocity, or three `rate`s of a position.
mechc computes the positions, velocities and accelerations of every point exactly, and a
measure's derivatives from them with the chain rule, so a jerk is not available. Measure at
most the second derivative of a position. Measures are evaluated to the second derivative of
anything, so three `rate`s of the time (`rate(rate(rate(t)))`) are refused too."""),
    "M0616": (None, """
A number with a compound unit raised to a power without brackets: `5 mm/s^2`. A unit belongs
to its number, and `^` applies to the quantity before it, so `5 mm/s^2` is `(5 mm/s)^2`, the
square of a speed, never an acceleration; mechc has no unit `mm/s^2`. For an acceleration
write `5 mm/s / 1 s` (`rad/s / 1 s` for an angular one); to raise the speed to a power, say so
with brackets: `(5 mm/s)^2`."""),
    # ---- M07xx animation
    "M0670": (None, """
Shown only by the language server (`mechc lsp`, docs/editors.md): compiling the file in the
editor raised an exception inside mechc. That is a bug in mechc, never a problem in your file;
the message names the exception. The server reports it as this diagnostic, on the first line
of the file, instead of stopping, and every other feature keeps answering; the next change of
the file is analysed afresh. Run `mechc check` on the saved file for the command line's
report (with `MECHC_BACKTRACE=1` for where it failed), and please report the bug with the
file."""),
    "M0680": (None, """
`mechc sample -o OUT` found something at OUT that it will not change. Either OUT holds a
dataset that another command made: a different file or source text, `-n`, `--method`,
`--seed`, `--steps`, `--duration`, `--param`, `--dtype`, `--keep`, `--max-invalid-fraction` or
`--chunk` (each difference is a note). Running the *same* command again completes an
interrupted dataset and changes nothing that is there; a different one would mix two runs'
designs, so it is refused. Pass `--force` to replace the dataset, or name another OUT. Or OUT is
not a dataset at all (a file, a folder of other things, a Zarr store that `mechc sample` did
not write, or one written by a newer mechc): that is never replaced, even with `--force`."""),
    "M0681": (None, """
A filtered run (`--keep valid`, `--keep partly`, `--max-invalid-fraction`) draws candidates in
order until N of them pass, and gives up when a topology has used `--max-candidates`
(default 1000 × N) or when, after ten chunks, the share that passes says it would need more.
The message gives the share that passed. The params' ranges are mostly outside the region where
the mechanism assembles (a crank too long for its coupler and rocker, say): narrow them, ask for
fewer designs, or raise `--max-candidates`. The candidates already tried stay in OUT, and the
same command with a larger limit goes on from them."""),
    "M0682": (None, """
`mechc sample` varies the params that have an `in LO .. HI` range (and that `--param` does not
fix); this mechanism has none, so every design would be the same one. Give the params to vary a
range in the file (`param r2 = 20 mm in 15 mm .. 25 mm`), or simulate the one design with
`mechc run`."""),
    "M0683": (None, """
The files of one dataset (several files, or a folder) are sampled at different numbers of
steps, but the dataset's arrays have one `sample` axis shared by every design. Give the files
the same `simulate { steps N }`, or pass `--steps N` (durations may differ: each design's times
are row 0 of its `Phi`)."""),
    "M0684": (None, """
`--scheduler tcp://HOST:PORT` names a dask scheduler that did not answer within a few seconds
(nothing listens there, a firewall, a typo in the address). Start a scheduler and workers
(`dask scheduler`, then `dask worker tcp://HOST:8786` on each machine; docs/datasets.md), check
the address it prints, or leave `--scheduler` out to run on this machine's cores."""),
    "M0701": (None, """
`mechc animate` was asked for an MP4 video (`-o NAME.mp4`), and MP4s are encoded by the ffmpeg
program, which is not installed (mechc looks for `ffmpeg` on PATH), or which ran and could not
encode the video (then the note gives the last line ffmpeg printed; a build of ffmpeg without
the H.264 encoder `libx264` is the usual cause). mechc checks for ffmpeg before it simulates,
so nothing is drawn and nothing is written. Install ffmpeg (`apt install ffmpeg`, `brew install
ffmpeg`, or a build from ffmpeg.org), or write one of the formats that need nothing else: a GIF
(`-o NAME.gif`) or a self-contained HTML page with play/pause and a scrubber
(`-o NAME.html`)."""),
    "M0702": (None, """
The output cannot be written there (no such folder, `-o` names a folder, no permission, a read-only
or full disk): exit 1, the old file kept, no temporary; in Python `OutputError`, an `OSError`."""),
    "M0703": (None, """
`mechc plot --y` names something that is neither a measure of the mechanism, nor a point's
quantity (`B.x`, `B.y`, `B.vx`, `B.vy`, `B.v`, `B.ax`, `B.ay`, `B.a`), nor a drive. The help
lists what there is. Spell the name as the file does (`mechc plot` reads the same `.mech`)."""),
    "M0704": (None, """
`mechc plot --x` is neither `t` (the time, the default) nor the name of one of the mechanism's
drives (its value: the crank angle of a rotary drive, the stroke of a linear one)."""),
    "M0705": (None, """
`mechc plot -o` writes a PNG (`.png`) or an SVG (`.svg`) picture; the file named has another
suffix. Name the output `NAME.png` or `NAME.svg`."""),
    "M0706": (None, """
`mechc plot` without `--y` draws the mechanism's measures, and this mechanism has none. Give
the quantities to draw (`--y B.vx,B.vy`), or add `measure` lines to the file."""),
}
