//! A small markdown builder: the blocks reports are made of (headings, paragraphs, lists, tables
//! with aligned columns, code blocks, figures), each followed by a blank line.

/// A markdown document under construction.
#[derive(Debug, Default)]
pub struct Document {
    markdown: String,
}

/// A pipe table: a header row, each column's alignment, and rows of as many cells.
#[derive(Debug)]
pub struct Table {
    header: Vec<String>,
    align: Vec<Align>,
    rows: Vec<Vec<String>>,
}

/// How a table column's cells are aligned.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Align {
    /// As the renderer aligns text (to the left).
    #[default]
    Text,
    /// To the right, as numbers are.
    Right,
}

/// A figure of a report: the PNG's file name in the report's directory and its caption.
#[derive(Debug)]
pub struct Figure {
    pub file: String,
    pub caption: String,
}

impl Document {
    pub fn new() -> Self {
        Self::default()
    }

    /// `# text` for level 1, `## text` for level 2, and so on.
    pub fn heading(&mut self, level: usize, text: &str) {
        self.markdown.push_str(&"#".repeat(level));
        self.markdown.push(' ');
        self.block(text);
    }

    pub fn paragraph(&mut self, text: &str) {
        self.block(text);
    }

    /// One paragraph of several lines, each on its own line of the file.
    pub fn lines<S: AsRef<str>>(&mut self, lines: impl IntoIterator<Item = S>) {
        let lines: Vec<S> = lines.into_iter().collect();
        let text: Vec<&str> = lines.iter().map(AsRef::as_ref).collect();
        self.block(&text.join("\n"));
    }

    /// A bulleted list, one item per line.
    pub fn list<S: AsRef<str>>(&mut self, items: impl IntoIterator<Item = S>) {
        self.lines(items.into_iter().map(|item| format!("- {}", item.as_ref())));
    }

    /// A fenced code block of preformatted text (a column-aligned table, say).
    pub fn code(&mut self, text: &str) {
        self.markdown.push_str("```\n");
        self.markdown.push_str(text);
        if !text.is_empty() && !text.ends_with('\n') {
            self.markdown.push('\n');
        }
        self.block("```");
    }

    pub fn table(&mut self, table: &Table) {
        let line = |cells: &[String]| format!("| {} |", cells.join(" | "));
        let rule: String = table
            .align
            .iter()
            .map(|align| match align {
                Align::Text => "---|",
                Align::Right => "---:|",
            })
            .collect();
        let mut lines = vec![line(&table.header), format!("|{rule}")];
        lines.extend(table.rows.iter().map(|row| line(row)));
        self.lines(lines);
    }

    /// The image, then its caption in italics below it.
    pub fn figure(&mut self, figure: &Figure) {
        let Figure { file, caption } = figure;
        self.paragraph(&format!("![{caption}]({file})"));
        self.paragraph(&format!("*{caption}*"));
    }

    /// The document, ending on its last line.
    pub fn into_markdown(self) -> String {
        let mut text = self.markdown.trim_end().to_string();
        text.push('\n');
        text
    }

    fn block(&mut self, text: &str) {
        self.markdown.push_str(text);
        self.markdown.push_str("\n\n");
    }
}

impl Table {
    /// A table of columns aligned as text.
    pub fn new<S: Into<String>>(header: impl IntoIterator<Item = S>) -> Self {
        Self::aligned(header.into_iter().map(|name| (name, Align::Text)))
    }

    /// A table of columns each aligned as given.
    pub fn aligned<S: Into<String>>(columns: impl IntoIterator<Item = (S, Align)>) -> Self {
        let (header, align) = columns
            .into_iter()
            .map(|(name, align)| (name.into(), align))
            .unzip();
        Self {
            header,
            align,
            rows: Vec::new(),
        }
    }

    /// Appends a row; it has a cell per column of the header.
    pub fn row(&mut self, cells: Vec<String>) {
        debug_assert_eq!(
            cells.len(),
            self.header.len(),
            "a row of {} cells in a table of {} columns",
            cells.len(),
            self.header.len()
        );
        self.rows.push(cells);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_followed_by_a_blank_line() {
        let mut doc = Document::new();
        doc.heading(2, "Points");
        doc.paragraph("A sentence.");
        doc.lines(["first", "second"]);
        doc.list(["a", "b"]);
        doc.code("x  y\n1  2\n");
        let mut table = Table::new(["k", "v"]);
        table.row(vec!["1".into(), "2".into()]);
        doc.table(&table);
        let mut numbers = Table::aligned([("path", Align::Text), ("trials", Align::Right)]);
        numbers.row(vec!["cpu".into(), "16".into()]);
        doc.table(&numbers);
        doc.figure(&Figure {
            file: "f.png".into(),
            caption: "A figure".into(),
        });
        assert_eq!(
            doc.into_markdown(),
            "## Points\n\nA sentence.\n\nfirst\nsecond\n\n- a\n- b\n\n```\nx  y\n1  2\n```\n\n\
             | k | v |\n|---|---|\n| 1 | 2 |\n\n| path | trials |\n|---|---:|\n| cpu | 16 |\n\n\
             ![A figure](f.png)\n\n*A figure*\n"
        );
    }

    #[test]
    fn a_code_block_closes_on_its_own_line() {
        let mut doc = Document::new();
        doc.code("no line end");
        doc.code("");
        assert_eq!(doc.into_markdown(), "```\nno line end\n```\n\n```\n```\n");
    }
}
