// The report's PDF: the same sections as the HTML (report.html.j2), laid out by Typst.
// Every word comes from content.json as a string, never as markup: a run id holding
// "#", "$", "*" or "]" is printed as it is. A4 portrait; each page carries the
// report's name, its page number and the section it continues.
#let data = json("content.json")
// a long word (hash, path) comes cut into pieces at zero-width spaces: each piece is a
// box, so a line may break between them and the text copied out has no extra character
#let w(s) = if s.contains("\u{200b}") { s.split("\u{200b}").map(p => box(p)).join() } else { s }
#let meta = data.meta
#let ink = rgb("#1d3557")
#let grey = rgb("#555555")
#let red = rgb("#a4161a")

#set document(title: meta.title)
#set text(font: "DejaVu Sans", size: 8.5pt, lang: "en", hyphenate: false)
#set par(justify: false, leading: 0.55em, spacing: 0.9em)
#set page(paper: "a4", margin: (x: 14mm, top: 19mm, bottom: 16mm),
  header: context {
    let page-no = here().page()
    let here-on = query(heading.where(level: 1)).filter(h => h.location().page() == page-no)
    let before = query(heading.where(level: 1).before(here()))
    // a page that does not open with a heading continues the last one before it
    let opens = here-on.len() > 0 and here-on.first().location().position().y < 19mm + 6pt
    set text(7pt, fill: grey)
    grid(columns: (1fr, auto), meta.header,
      if not opens and before.len() > 0 [#before.last().body (continued)])
  },
  footer: context align(right, text(7pt, fill: grey)[page #counter(page).display()]))
#show heading.where(level: 1): set text(13pt, fill: ink)
#show heading.where(level: 2): set text(10.5pt, fill: ink)
#show heading: set block(above: 1.2em, below: 0.6em)
#set table.cell(breakable: false)
#set table(stroke: 0.4pt + rgb("#bbbbbb"), inset: (x: 3pt, y: 2pt), align: left + top)
#show figure.where(kind: table): set block(breakable: true)
#show figure.caption: set text(7.5pt, style: "italic", fill: grey)
#set figure(gap: 0.4em)

#heading(level: 1, w(meta.heading))
#if meta.description != "" { text(10pt, w(meta.description)); parbreak() }
#text(8pt, meta.generated) \
#text(7pt, w(meta.manifest))

#let tbl(t) = {
  let n = t.columns.len()
  set text(if n > 8 { 6pt } else if n > 5 { 6.8pt } else { 7.5pt })
  // the caption sticks to its table: a page never ends on a caption alone
  if t.caption != "" {
    block(sticky: true, below: 0.4em, width: 100%,
          align(center, text(7.5pt, style: "italic", fill: grey, w(t.caption))))
  }
  align(center, table(columns: n, fill: (x, y) => if y == 0 { rgb("#e9ecef") },
    table.header(..t.columns.map(c => text(weight: "bold", w(c)))),
    ..t.rows.flatten().map(w)))
  v(0.6em)
}

#for s in data.sections {
  let body = {
    heading(level: s.level - 1, w(s.title))
    if s.text != "" {
      if s.verdict { text(11pt, weight: "bold", w(s.text)) } else { w(s.text) }
      parbreak()
    }
    for p in s.paragraphs { w(p); parbreak() }
    if s.error != "" { text(fill: red, weight: "bold", w("FAILED: " + s.error)); parbreak() }
    for t in s.tables { tbl(t) }
    for f in s.figures {
      figure(image(f.file, width: f.width * 1pt), numbering: none, caption: w(f.caption))
    }
  }
  if s.verdict {
    block(stroke: 1.5pt + (if s.stop { red } else { ink }), radius: 4pt, inset: 8pt,
          width: 100%, fill: rgb("#f8f9fb"), breakable: true, body)
  } else { body }
}
